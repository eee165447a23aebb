"""What lifts the push FCN's ranking? Pre-training runs that differ in one lever, compared on validation.

Each run folder (``scripts/pretrain.py``) holds ``config.yaml`` and ``curve.jsonl`` (one line per validation on
the validation push data: within-state Spearman(Q, gain) and the gain of each state's highest-Q push, of its
mean push and of its best, in points). A run is summarised at its best validation by Spearman (the rule
that picks ``model.pt``); the headroom it takes is (chosen - mean) / (best - mean) of the best-of-16 gap.
The Spearman's standard error over 98 validation states is about 0.035 (``results/learned/README.md``).
"""

from __future__ import annotations

import json
from pathlib import Path

CACHE = Path("runs/push_obs_cache")
"""The observation cache pre-training fills (``PretrainConfig.cache_dir``'s default)."""


def validation_states(validation: Path = Path("data/push_data_val")):
    """The validation push data, its state groups with the episode's own target (the states pre-training
    validates on) and their observation cache: ``(dataset, groups, cache)``."""
    from aer.learning.pretrain import load_groups
    from aer.pushdata.dataset import ObservationCache

    data, groups = load_groups(validation, grasp_term="none")
    return data, groups[groups["own"]], ObservationCache(CACHE, data.episode)


def best_validation(run_dir: Path) -> dict:
    """The ``curve.jsonl`` row of ``run_dir`` with the highest Spearman, plus ``last_update`` (the run's
    last validated update) and ``headroom`` (fraction of the best-of-16 gap its highest-Q push takes)."""
    rows = [json.loads(line) for line in (Path(run_dir) / "curve.jsonl").read_text().splitlines()]
    best = max(rows, key=lambda r: r["spearman"])
    headroom = (best["chosen_gain_pts"] - best["mean_gain_pts"]) / (best["best_gain_pts"] - best["mean_gain_pts"])
    return {**best, "last_update": rows[-1]["update"], "wall_min": rows[-1]["wall_s"] / 60, "headroom": headroom}


def differences(run_dir: Path, baseline_dir: Path) -> str:
    """The fields of ``run_dir``'s config that differ from ``baseline_dir``'s, as ``key: value``; each is read
    with ``aer.config.load_config`` (a field a run's file lacks, made before the field existed, is at its
    ``PretrainConfig`` default)."""
    from aer.config import load_config, to_dict
    from aer.learning.pretrain import PretrainConfig

    ignored = {"name", "resume", "runs_root", "dataset", "validation", "cache_dir", "wandb", "updates"}

    def flat(d: dict, prefix: str = "") -> dict:
        out = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    mine, theirs = (flat(to_dict(load_config(PretrainConfig, Path(d) / "config.yaml"))) for d in (run_dir, baseline_dir))
    changed = [f"{k}: {v}" for k, v in mine.items() if k not in ignored and theirs.get(k) != v]
    return ", ".join(changed) or "(the baseline)"


def report(run_dirs: list[Path], command: str) -> str:
    """Markdown: one row per run at its best validation Spearman; the first run is the baseline."""
    lines = [f"Made by `{command}`.", "",
             "| run | lever (config fields that differ from the first run's) | best at update | validated up to | Spearman | "
             "highest-Q push | state's mean | state's best | headroom taken | wall min |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for run in run_dirs:
        b = best_validation(run)
        lines.append(f"| `{Path(run).name}` | {differences(run, run_dirs[0])} | {b['update']} | {b['last_update']} | {b['spearman']:.3f} | "
                     f"{b['chosen_gain_pts']:.1f} | {b['mean_gain_pts']:.1f} | {b['best_gain_pts']:.1f} | {100 * b['headroom']:.0f} % | {b['wall_min']:.1f} |")
    return "\n".join(lines) + "\n"


def training_fit(model: Path, dataset: Path = Path("data/push_data"), trained_piles: int = 500, states: int = 150, seed: int = 0,
                 validation: Path = Path("data/push_data_val")) -> dict:
    """Does the model fit what it was trained on? ``pretrain.rank_metrics`` (own targets, below 90 % visible)
    on ``states`` random groups of the first ``trained_piles`` piles of ``dataset`` (trained on) and on as
    many of its later piles (the same distribution, never trained on), and on every validation state, as
    pre-training validates (``validation``). Renders only piles not yet in the observation cache
    (``runs/push_obs_cache``)."""
    import torch

    from aer.learning.model_io import load_model
    from aer.learning.pretrain import load_groups, rank_metrics
    from aer.pushdata.dataset import ObservationCache

    net = load_model(model).eval()
    data, groups = load_groups(dataset, grasp_term="none")
    trained = torch.isin(groups["pile"], torch.as_tensor(sorted(data.piles)[:trained_piles]))
    eligible = (groups["visibility"] < 0.9) & groups["own"]
    cache = ObservationCache(CACHE, data.episode)
    out = {}
    for name, keep in (("trained_on", eligible & trained), ("not_trained_on", eligible & ~trained)):
        part = groups[keep]
        part = part[torch.randperm(len(part), generator=torch.Generator().manual_seed(seed))[:states]]
        out[name] = rank_metrics(net, data, cache, part)
    val_data, val_groups, val_cache = validation_states(validation)
    out["validation"] = rank_metrics(net, val_data, val_cache, val_groups)
    return out


def data_curve(run_dirs: list[Path], command: str, out: Path, validation: Path = Path("data/push_data_val")) -> str:
    """The learning curve over data: each run's ``model.pt`` (its best validation) ranked again on every
    validation state by today's code, against the piles it trained on (``max_piles``, 0: the whole
    dataset). Writes ``out`` (markdown) and ``out`` with ``.png`` (Spearman with its standard error against
    piles, log scale, beside :func:`distance_ranking`'s rule); returns the markdown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aer.config import load_config
    from aer.learning.model_io import load_model
    from aer.learning.pretrain import PretrainConfig, rank_metrics
    from aer.pushdata.dataset import PushDataset

    val_data, val_groups, cache = validation_states(validation)
    rows = []
    for run in run_dirs:
        config = load_config(PretrainConfig, Path(run) / "config.yaml")
        piles = config.max_piles or len(PushDataset(config.dataset).piles)
        metrics = rank_metrics(load_model(Path(run) / "model.pt").eval(), val_data, cache, val_groups)
        rows.append({"run": Path(run).name, "piles": piles, "directions": config.network.directions, **best_validation(run), **metrics})
    rows.sort(key=lambda r: r["piles"])
    figure, axis = plt.subplots(figsize=(5, 3.5))
    for mode in sorted({r["directions"] for r in rows}):
        mine = [r for r in rows if r["directions"] == mode]
        axis.errorbar([r["piles"] for r in mine], [r["spearman"] for r in mine], yerr=[r["spearman_se"] for r in mine], marker="o", capsize=3, label=mode)
    baseline = distance_ranking(validation)["spearman"]
    axis.axhline(baseline, color="0.5", linestyle="--", label=f"no learning: the closer push first ({baseline:.3f})")
    piles = sorted({r["piles"] for r in rows})
    axis.set(xscale="log", xlabel="training piles", ylabel="validation Spearman(Q, gain)", title="The push FCN's ranking against its data")
    axis.set_xticks(piles, [str(p) for p in piles])
    axis.minorticks_off()
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(out.with_suffix(".png"), dpi=120)
    lines = [f"Made by `{command}`: each run's `model.pt` ranked on the {rows[0]['states']} validation states by the code of this "
             f"commit (rotate mode's padded turns), so a run trained before the padding fix may differ from its `curve.jsonl`. "
             f"Plot: `{out.with_suffix('.png').name}`.", "",
             "| run | mode | training piles | best at update | Spearman (standard error) | highest-Q push | state's mean | state's best |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    lines += [f"| `{r['run']}` | {r['directions']} | {r['piles']} | {r['update']} | {r['spearman']:.3f} ({r['spearman_se']:.3f}) | "
              f"{r['chosen_gain_pts']:.1f} | {r['mean_gain_pts']:.1f} | {r['best_gain_pts']:.1f} |" for r in rows]
    text = "\n".join(lines) + "\n"
    out.write_text(text)
    return text


VIEWS = {"identity": [(False, 0)], "mirror": [(False, 0), (True, 0)], "d4": [(m, k) for m in (False, True) for k in (0, 4, 8, 12)]}
"""Symmetric views of a state averaged at test time: (mirrored across the row axis, turned by k x 22.5 deg);
quarter turns and the mirror are exact on the grid, and each maps the pushes with the maps."""


def view_q(models: list[Path], views: str = "d4", validation: Path = Path("data/push_data_val")) -> dict:
    """Each model's Q of every validation state's executed pushes under each view of ``VIEWS[views]``:
    ``q`` (models, views, states, K) float32, ``gain`` (states, K) and ``executed`` (states, K) bool."""
    import numpy as np
    import torch

    from aer.learning.model_io import load_model
    from aer.learning.push_groups import group_inputs, input_tensors, mirror_batch, turn_batch

    data, groups, cache = validation_states(validation)
    nets = [load_model(m).eval() for m in models]
    q = np.zeros((len(nets), len(VIEWS[views]), len(groups), groups["action"].shape[1]), np.float32)
    with torch.no_grad():
        for start in range(0, len(groups), 8):
            part = groups[start:start + 8]
            maps, action = group_inputs(data, cache, part, nets[0].input_keys[2:]), torch.where(part["executed"], part["action"], -1)
            for v, (mirror, turn) in enumerate(VIEWS[views]):
                m, a = (mirror_batch(maps, action, torch.ones(len(part), dtype=torch.bool)) if mirror else (maps, action))
                m, a = turn_batch(m, a, torch.full((len(part),), turn)) if turn else (m, a)
                for n, net in enumerate(nets):
                    q[n, v, start:start + len(part)] = net.q_at(*input_tensors(m), a).numpy()
    return {"q": q, "gain": groups["gain"].numpy(), "executed": groups["executed"].numpy()}


def ensemble_report(models: list[Path], arrays: dict, command: str) -> str:
    """Markdown: validation ranking of each model alone and of their mean Q, each under one view, the
    mirror pair and the eight D4 views (``arrays``: :func:`view_q`; with views 'identity', the one view only)."""
    from aer.learning.pretrain import ranking_summary

    q, gain, executed = arrays["q"], arrays["gain"], arrays["executed"]
    view_sets = {"one view": [0], "with its mirror": [0, 4], "D4 (8 views)": list(range(8))} if q.shape[1] == 8 else {"one view": [0]}

    def summary(model_ids: list[int], views: list[int]) -> dict:
        mean = q[model_ids][:, views].mean((0, 1))
        return ranking_summary([mean[s][executed[s]] for s in range(len(gain))], [gain[s][executed[s]] for s in range(len(gain))])

    lines = [f"Made by `{command}`: Q averaged over models and over exact symmetric views of each validation state "
             "(quarter turns and the mirror across the row axis, the pushes mapped with the maps).", "",
             "| models | views | Spearman (standard error) | highest-Q push | state's mean | state's best | headroom taken |",
             "|---|---|---:|---:|---:|---:|---:|"]
    sets = [[i] for i in range(len(models))] + ([list(range(len(models)))] if len(models) > 1 else [])
    for ids in sets:
        for name, views in view_sets.items():
            s = summary(ids, views)
            headroom = (s["chosen_gain_pts"] - s["mean_gain_pts"]) / (s["best_gain_pts"] - s["mean_gain_pts"])
            label = " + ".join(f"`{Path(models[i]).parent.name if Path(models[i]).name == 'model.pt' else Path(models[i]).name}`" for i in ids)
            lines.append(f"| {label} | {name} | {s['spearman']:.3f} ({s['spearman_se']:.3f}) | {s['chosen_gain_pts']:.1f} | "
                         f"{s['mean_gain_pts']:.1f} | {s['best_gain_pts']:.1f} | {100 * headroom:.0f} % |")
    return "\n".join(lines) + "\n"


def distance_ranking(validation: Path = Path("data/push_data_val")) -> dict:
    """The ranking of a rule with no learning: a push's Q is minus its start cell's distance to the nearest
    cell where the target is seen (cv2's distance transform of the target mask). ``ranking_summary`` over
    the validation states, as the FCNs are ranked."""
    from aer.learning.pretrain import ranking_summary

    closeness, gain, executed = _closeness(validation)
    return ranking_summary([closeness[s][executed[s]] for s in range(len(gain))], [gain[s][executed[s]] for s in range(len(gain))])


def distance_blend(model: Path, weights: tuple[float, ...] = (0.0, 0.25, 0.5, 1.0, 2.0), validation: Path = Path("data/push_data_val")) -> list[dict]:
    """A second opinion with other errors than a second network's: ``model``'s Q plus ``weight`` x the
    distance rule of :func:`distance_ranking`, each standardised over a state's executed pushes (zero mean,
    unit spread), ranked on the validation states per weight (0: the model alone)."""
    import numpy as np

    from aer.learning.pretrain import ranking_summary

    q = view_q([model], "identity", validation)["q"][0, 0]
    closeness, gain, executed = _closeness(validation)

    def standard(x: np.ndarray) -> np.ndarray:
        return (x - x.mean()) / (x.std() + 1e-9)

    rows = []
    for weight in weights:
        blended = [standard(q[s][executed[s]]) + weight * standard(closeness[s][executed[s]]) for s in range(len(gain))]
        rows.append({"weight": weight, **ranking_summary(blended, [gain[s][executed[s]] for s in range(len(gain))])})
    return rows


def _closeness(validation: Path):
    """Minus each validation push's start-cell distance to the nearest seen target cell, cells:
    ``(closeness, gain, executed)``, each (states, K) as the groups hold them (unexecuted slots too)."""
    import cv2
    import numpy as np

    from aer.geometry import decode_action
    from aer.learning.push_groups import group_inputs

    data, groups, cache = validation_states(validation)
    masks = group_inputs(data, cache, groups)[:, 1].numpy() > 0
    closeness = np.zeros(groups["action"].shape, np.float32)
    for s in range(len(groups)):
        _, row, col = decode_action(groups["action"][s].numpy())
        closeness[s] = -cv2.distanceTransform((~masks[s]).astype(np.uint8), cv2.DIST_L2, 5)[row, col]
    return closeness, groups["gain"].numpy(), groups["executed"].numpy()


def smoothed_push(net, radius_cells: int):
    """A policy ``(height, target_mask, action_mask) -> action``: the learned push after each direction's Q map
    is averaged over the valid pushes whose start lies within ``radius_cells`` (a disk; 0: the product's own
    choice, ``aer.learning.policies.learned_push``).
    A push's gain changes little when its start moves 2 mm (0.85-0.90 agreement), while a single argmax over
    about 10^5 valid pushes might pick the Q map's outliers: this asks whether the neighbourhood's mean picks
    better (``smoothed.md``: it does not)."""
    import cv2
    import numpy as np
    import torch

    from aer.geometry import NUM_DIRECTIONS, ROI
    from aer.learning.policies import learned_push

    if radius_cells == 0:
        return lambda height, target_mask, action_mask: learned_push(net, height, target_mask, action_mask)
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_cells + 1, 2 * radius_cells + 1)).astype(np.float32)

    def policy(height, target_mask, action_mask) -> int:
        with torch.no_grad():
            q = net(height, target_mask).reshape(NUM_DIRECTIONS, ROI, ROI).numpy()
        valid = action_mask.numpy().reshape(NUM_DIRECTIONS, ROI, ROI).astype(np.float32)
        summed = np.stack([cv2.filter2D(q[k] * valid[k], -1, disk, borderType=cv2.BORDER_CONSTANT) for k in range(NUM_DIRECTIONS)])
        counts = np.stack([cv2.filter2D(valid[k], -1, disk, borderType=cv2.BORDER_CONSTANT) for k in range(NUM_DIRECTIONS)])
        q = summed / np.maximum(counts, 1e-6)
        return int(np.where(valid.reshape(-1) > 0, q.reshape(-1), -np.inf).argmax())

    return policy


def smoothing_report(radii: list[int], rows: dict[int, list[dict]], command: str) -> str:
    """Markdown: each radius's own push on the validation states (``rows``: radius -> ``policy_push.run`` rows),
    paired with the first radius's (the plain argmax when it is 0), and its share of the best-of-16 headroom."""
    import numpy as np

    from aer.evaluation.stats import mean_interval

    base = {r["seed"]: r for r in rows[radii[0]] if r["random_gains"]}
    mean = np.array([100 * np.mean(r["random_gains"]) for r in base.values()])
    best = np.array([100 * np.max(r["random_gains"]) for r in base.values()])
    lines = [f"Made by `{command}`: the learned push after each direction's Q map is averaged over the valid pushes whose "
             f"start lies within the radius (`smoothed_push`), tried from each of {len(base)} validation start states "
             "(`aer.evaluation.policy_push`; per radius `<out>_<radius>.md` and `.json`). Points of the target's visibility; "
             "paired Student-t 95 % intervals.", "",
             f"| radius, cells of 2 mm | own push | minus radius {radii[0]} (paired) | share of the headroom (mean {mean.mean():.1f}, best {best.mean():.1f}) |",
             "|---:|---:|---:|---:|"]
    for radius in radii:
        by_seed = {r["seed"]: r for r in rows[radius]}
        gain = np.array([100 * by_seed[s]["gain"] for s in base])
        diff = mean_interval(gain - np.array([100 * r["gain"] for r in base.values()]))
        lines.append(f"| {radius} | {gain.mean():.1f} | {diff.value:+.1f} [{diff.low:.1f}, {diff.high:.1f}] | "
                     f"{(gain.mean() - mean.mean()) / (best.mean() - mean.mean()):.0%} |")
    return "\n".join(lines) + "\n"
