"""Does the FCN rank pushes? Several pushes from the same start state, their real visibility gains, and Q.

For each pile (validation seeds, never Table 1's; the training episode config, so the start is a state
that needs a push), the scene is reset again before every candidate push, so each push starts from the
same state: the FCN's greedy push, the heuristic push and ``random_pushes`` uniformly drawn valid pushes.
Each is executed in the real simulator (push, look, grasp attempt) and scored by its visibility gain.
:func:`write_report` writes ``<out>.json`` (every push: kind, action, Q, gain, reward, planner status) and
``<out>.md``: the mean gain per kind, how much the gain varies between pushes of one pile against between
piles, the rank correlation of Q with the gain within each pile, and what picking the executed push of
highest Q gains against the pile's mean and best executed push.

With ``rescore``, the executed pushes of one or more reports are ranked again with another model, without
pushing: each pile is reset (about 2 s) and every push's Q is that model's at the start state (kinds keep
saying how the push was first chosen). Entry point: ``python -m studies.push_ranking``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from tqdm import tqdm

from aer import seeds
from aer.config import ConfigError, check, load_config, to_dict
from aer.episode.env import AEReorientEnv
from aer.learning.model_io import load_model
from aer.learning.policies import heuristic_push, learned_push, random_push
from aer.learning.train_config import TrainConfig


@dataclass(frozen=True)
class RankingConfig:
    model: Path = Path("results/learned/model.pt")
    """The FCN to rank pushes with."""
    train_config: Path = Path("configs/train.yaml")
    """Whose episode config (objects, reward, skills) the piles use."""
    first_seed: int = seeds.VALIDATION.first
    """First pile seed (``aer.seeds.VALIDATION``: never a Table 1 or training scene)."""
    piles: int = 30
    """Start states (piles that need a push)."""
    random_pushes: int = 8
    """Uniformly drawn valid pushes per pile, besides the greedy and the heuristic one."""
    out: Path = Path("studies/push_ranking/push_ranking")
    """Report path without suffix (``<out>.json`` and ``<out>.md`` are written; dots in the name stay)."""
    rescore: tuple[Path, ...] = ()
    """``.json`` reports of this script whose executed pushes ``model`` ranks again (no pushes; their piles,
    episode config and gains are reused, ``train_config``/``first_seed``/``piles``/``random_pushes`` ignored)."""

    def __post_init__(self):
        check(Path(self.model).is_file(), "model", f"no model file {self.model}: train one (scripts/train.py) or pass --model")
        check(self.piles >= 1 and self.random_pushes >= 2, "random_pushes", "need piles >= 1 and random_pushes >= 2")
        missing = [str(r) for r in self.rescore if not Path(r).is_file()]
        check(not missing, "rescore", f"no report {', '.join(missing)}: give .json files written by this script")


def rank_pushes(env: AEReorientEnv, net, seed: int, random_pushes: int, rng: np.random.Generator) -> dict:
    """One pile: the start state's visibility and, per candidate push, its Q value and real outcome."""
    env.set_seed(seed)
    start = env.reset()
    candidates = [("greedy", learned_push(net, start["height"], start["target_mask"], start["action_mask"])),
                  ("heuristic", heuristic_push(start["height"], start["target_mask"], start["action_mask"], rng))]
    candidates += [("random", random_push(start["action_mask"], rng)) for _ in range(random_pushes)]
    pushes = []
    for index, (kind, action) in enumerate(candidates):
        if index == 0:  # the reset that chose the candidates is the first push's start
            td = start.clone()
        else:
            env.set_seed(seed)
            td = env.reset()
        same_start = bool(torch.equal(td["height"], start["height"]) and torch.equal(td["visibility"], start["visibility"]))
        td["action"] = torch.tensor(action)
        out = env.step(td)["next"]
        pushes.append({
            "kind": kind, "action": int(action), "status": env.state.last_push.status,
            "executed": bool(env.state.last_push.swept), "gain": float(out["visibility"] - start["visibility"]),
            "reward": float(out["reward"]), "same_start": same_start,
        })
    return with_q({"seed": seed, "scenes_skipped": env.state.scenes_skipped, "visibility": float(start["visibility"]), "pushes": pushes}, start, net)


def start_state(env: AEReorientEnv, pile: dict) -> TensorDict:
    """A report's pile reset again: its start state (checked against the report's visibility), not pushed."""
    env.set_seed(pile["seed"])
    start = env.reset()
    if abs(float(start["visibility"]) - pile["visibility"]) > 1e-6:
        raise RuntimeError(f"seed {pile['seed']}: the reset shows visibility {float(start['visibility']):.4f}, the report "
                           f"{pile['visibility']:.4f}; use the code and episode config that made the report")
    return start


def with_q(pile: dict, start: TensorDict, net) -> dict:
    """The pile with every push's Q taken from ``net`` at the pile's ``start`` state."""
    with torch.no_grad():
        q = net(start["height"], start["target_mask"]).reshape(-1)
    return {**pile, "pushes": [{**p, "q": float(q[p["action"]])} for p in pile["pushes"]]}


def load_piles(reports: tuple[Path, ...]) -> tuple[list[dict], Path]:
    """The piles of several reports, and the one episode config they all ran (refused if they differ)."""
    data = [json.loads(Path(path).read_text()) for path in reports]
    train_configs = {report["config"]["train_config"] for report in data}
    if len(train_configs) > 1:
        raise ConfigError(f"the reports ran different episode configs ({', '.join(sorted(train_configs))}); use them separately")
    return [pile for report in data for pile in report["piles"]], Path(train_configs.pop())


def spearman(x: list[float], y: list[float]) -> float:
    """Rank correlation of two equally long lists (average ranks for ties); nan when either is constant."""
    from scipy.stats import spearmanr

    return float(spearmanr(x, y).statistic) if len(set(x)) > 1 and len(set(y)) > 1 else float("nan")


def summarize(piles: list[dict]) -> dict:
    """Mean gain per kind over executed pushes, within- vs between-pile spread of the random pushes' gains,
    and the mean within-pile rank correlation of Q with the gain (piles with >= 3 executed pushes)."""
    executed = [[p for p in pile["pushes"] if p["executed"]] for pile in piles]
    by_kind = {kind: [p["gain"] for pushes in executed for p in pushes if p["kind"] == kind] for kind in ("greedy", "heuristic", "random")}
    random_means = [np.mean([p["gain"] for p in pushes if p["kind"] == "random"]) for pushes in executed if any(p["kind"] == "random" for p in pushes)]
    within = [np.std([p["gain"] for p in pushes if p["kind"] == "random"], ddof=1) for pushes in executed if sum(p["kind"] == "random" for p in pushes) >= 2]
    rhos = [spearman([p["q"] for p in pushes], [p["gain"] for p in pushes]) for pushes in executed if len(pushes) >= 3]
    rhos = [r for r in rhos if not np.isnan(r)]
    return {
        "paired_vs_random": {kind: _paired_vs_random(executed, kind) for kind in ("greedy", "heuristic")},
        "piles": len(piles), "pushes": sum(len(p["pushes"]) for p in piles), "executed": sum(len(e) for e in executed),
        "all_starts_identical": all(p["same_start"] for pile in piles for p in pile["pushes"]),
        "mean_gain": {kind: (float(np.mean(g)) if g else None) for kind, g in by_kind.items()},
        "executed_by_kind": {kind: len(g) for kind, g in by_kind.items()},
        "random_gain_sd_within_pile": float(np.mean(within)) if within else None,
        "random_gain_sd_between_piles": float(np.std(random_means, ddof=1)) if len(random_means) > 1 else None,
        "q_gain_rank_correlation": {"mean": float(np.mean(rhos)) if rhos else None, "piles": len(rhos)},
        "highest_q": _highest_q(executed),
    }


def _highest_q(executed: list[list[dict]]) -> dict:
    """Over piles with >= 2 executed pushes: the mean gain of each pile's executed push of highest Q, of its
    mean and of its best executed push, and highest-Q minus mean (Student-t 95 % interval)."""
    from aer.evaluation.stats import mean_interval

    piles = [pushes for pushes in executed if len(pushes) >= 2]
    top = [max(pushes, key=lambda p: p["q"])["gain"] for pushes in piles]
    means = [float(np.mean([p["gain"] for p in pushes])) for pushes in piles]
    best = [max(p["gain"] for p in pushes) for pushes in piles]
    return {"piles": len(piles), "gain": _mean(top), "pile_mean_gain": _mean(means), "pile_best_gain": _mean(best),
            "minus_pile_mean": _interval(mean_interval(t - m for t, m in zip(top, means)))}


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _interval(estimate) -> dict:
    """An ``aer.evaluation.stats.Estimate`` as the report stores it: mean, low, high, piles."""
    return {"mean": estimate.value, "low": estimate.low, "high": estimate.high, "piles": estimate.count}


def _points_interval(interval: dict) -> str:
    """'4.5 pts [-0.9, 9.8]' from an :func:`_interval`."""
    return f"{_points(interval['mean'])} [{100 * interval['low']:.1f}, {100 * interval['high']:.1f}]"


def _paired_vs_random(executed: list[list[dict]], kind: str) -> dict:
    """A kind's gain minus the mean gain of the same pile's random pushes, over the piles where both were
    executed: mean, Student-t 95 % interval and number of piles."""
    from aer.evaluation.stats import mean_interval

    differences = []
    for pushes in executed:
        mine, random = [p["gain"] for p in pushes if p["kind"] == kind], [p["gain"] for p in pushes if p["kind"] == "random"]
        if mine and random:
            differences.append(mine[0] - float(np.mean(random)))
    return _interval(mean_interval(differences))


def _points(value: float | None) -> str:
    """A visibility fraction as points ('n/a' for None)."""
    return "n/a" if value is None else f"{100 * value:.1f} pts"


def _highest_q_line(top: dict) -> str:
    if not top["piles"]:
        return "- No pile has two executed pushes to choose between."
    lift = top["minus_pile_mean"]
    return (f"- Each pile's executed push of highest Q ({top['piles']} piles with >= 2 executed): {_points(top['gain'])}; "
            f"the pile's mean executed push {_points(top['pile_mean_gain'])}, its best {_points(top['pile_best_gain'])}; "
            f"highest Q minus mean, paired: {_points_interval(lift)}.")


def _seed_ranges(seeds: list[int]) -> str:
    """'300000-300029, 300100' for runs of consecutive seeds."""
    runs: list[list[int]] = []
    for seed in seeds:
        if runs and seed == runs[-1][1] + 1:
            runs[-1][1] = seed
        else:
            runs.append([seed, seed])
    return ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs) or "none"


def write_report(config: RankingConfig, piles: list[dict], summary: dict, fitted: dict | None = None) -> None:
    """``<out>.json`` and ``<out>.md``; ``fitted``: how ``python -m studies.fit_ranking`` made the model, if it did."""
    out = Path(config.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    data = {"config": to_dict(config), **({"fit": fitted} if fitted else {}), "summary": summary, "piles": piles}
    out.parent.joinpath(out.name + ".json").write_text(json.dumps(data, indent=1))
    lines = [
        "# Does the FCN rank pushes?", "",
        f"Made by `python -m studies.push_ranking --model {config.model}"
        + (f" --rescore {' '.join(map(str, config.rescore))}` (Q values from this model, pushes and gains from those reports)" if config.rescore else "`")
        + f" on the piles of seeds {_seed_ranges([pile['seed'] for pile in piles])}: "
        f"{summary['piles']} start states, {summary['pushes']} pushes ({summary['executed']} executed; the others the planner refused). "
        f"Every push started from the same state as the others of its pile: {summary['all_starts_identical']}.", "",
        *([f"The model was fitted by `{fitted['command']}`: {fitted['train_pushes']} training pushes from {fitted['train_states']} "
           f"start states, {fitted['updates']} updates; Huber loss over the training pushes {fitted['train_loss_before']:.3f} before, "
           f"{fitted['train_loss_after']:.3f} after.", ""] if fitted else []),
        "| Push | Executed | Mean visibility gain |", "|---|---|---|",
    ]
    lines += [f"| {kind} | {summary['executed_by_kind'][kind]} | {_points(summary['mean_gain'][kind])} |" for kind in ("greedy", "heuristic", "random")]
    rho = summary["q_gain_rank_correlation"]
    lines.append("")
    for kind, paired in summary["paired_vs_random"].items():
        if paired["piles"]:
            lines.append(f"- {kind} minus the mean of the same pile's random pushes, paired over {paired['piles']} piles: "
                         f"{_points_interval(paired)} (95 %, Student t).")
    lines += [
        f"- Random pushes' gain, SD within a pile (mean over piles): {_points(summary['random_gain_sd_within_pile'])}; "
        f"SD of the piles' mean random gain: {_points(summary['random_gain_sd_between_piles'])}.",
        f"- Spearman correlation of Q with the gain among one pile's executed pushes, mean over {rho['piles']} piles: "
        + ("n/a" if rho["mean"] is None else f"{rho['mean']:.2f}") + ".",
        _highest_q_line(summary["highest_q"]),
        "", "Per pile (gain in points; g: greedy, h: heuristic, r: random; x: refused by the planner):", "",
    ]
    for pile in piles:
        cells = [f"{p['kind'][0]} {100 * p['gain']:+.0f} (Q {p['q']:.2f})" if p["executed"] else f"{p['kind'][0]} x" for p in pile["pushes"]]
        lines.append(f"- seed {pile['seed']} (+{pile['scenes_skipped']} skipped), start {100 * pile['visibility']:.0f} %: " + ", ".join(cells))
    out.parent.joinpath(out.name + ".md").write_text("\n".join(lines) + "\n")


def main(config: RankingConfig) -> None:
    from aer.preflight import preflight

    if config.rescore:  # the reports' episode config, which the report then records
        report_piles, train_config = load_piles(config.rescore)
        config = replace(config, train_config=train_config)
    episode = load_config(TrainConfig, config.train_config).episode
    preflight(asset_set=episode.task.asset_set)
    env, net = AEReorientEnv(episode, seed=0), load_model(config.model)
    try:
        if config.rescore:
            piles = [with_q(pile, start_state(env, pile), net) for pile in tqdm(report_piles, desc="piles", unit="pile")]
        else:
            piles = _ranked_piles(env, net, config)
    finally:
        env.close()
    write_report(config, piles, summarize(piles))
    print(f"report -> {config.out}.md, {config.out}.json")


def _ranked_piles(env: AEReorientEnv, net, config: RankingConfig) -> list[dict]:
    """:func:`rank_pushes` on each pile, with a partial report after each (it survives an interruption)."""
    piles, rng = [], np.random.default_rng(0)
    for seed in tqdm(range(config.first_seed, config.first_seed + config.piles), desc="piles", unit="pile"):
        piles.append(rank_pushes(env, net, seed, config.random_pushes, rng))
        write_report(config, piles, summarize(piles))
    return piles
