"""``results/ceiling/ceiling.md`` from the ceiling's per-state records (``aer.evaluation.ceiling``):
the distribution of gains, each state's best and mean push, how repeatable a push's gain is, and the
same ceiling with every occluded object as the target; a figure beside it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def load_states(folder: Path) -> list[dict]:
    """Every measured (not skipped) state of every records file in ``folder``, by seed."""
    states = [json.loads(line) for path in sorted(Path(folder).glob("states-*.jsonl")) for line in path.read_text().splitlines() if line.strip()]
    return sorted((s for s in states if not s["skipped"]), key=lambda s: s["seed"])


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation of two (K,) samples (average ranks for ties); nan for K < 3."""
    if len(a) < 3:
        return float("nan")
    return float(np.corrcoef(_tie_ranks(np.asarray(a)), _tie_ranks(np.asarray(b)))[0, 1])


def _tie_ranks(x: np.ndarray) -> np.ndarray:
    order = np.argsort(x, kind="stable")
    ranks = np.empty(len(x))
    ranks[order] = np.arange(len(x), dtype=float)
    for value in np.unique(x):
        tied = x == value
        ranks[tied] = ranks[tied].mean()
    return ranks


def summarize(states: list[dict]) -> dict:
    """The report's numbers (gains in visibility points, i.e. x 100)."""
    gains = [np.array([p["gain"] for p in s["pushes"]]) * 100 for s in states]
    rewards = [np.array([p["reward"] for p in s["pushes"]]) for s in states]
    every = np.concatenate(gains)
    best, mean = np.array([g.max() for g in gains]), np.array([g.mean() for g in gains])
    twins = {}
    for kind in ("repeat", "cell", "direction", "best_cell"):
        pairs = [(s["pushes"][s["twins"][kind]["of"]]["gain"] * 100, s["twins"][kind]["gain"] * 100) for s in states if s["twins"].get(kind)]
        a, b = (np.array(v) for v in zip(*pairs)) if pairs else (np.zeros(0), np.zeros(0))
        twins[kind] = {"pairs": len(pairs), "spearman": spearman(a, b), "median_abs_diff": float(np.median(np.abs(a - b))) if pairs else float("nan"),
                       "mean_of": float(a.mean()) if pairs else float("nan"), "mean_twin": float(b.mean()) if pairs else float("nan")}
    objects = _every_object(states)
    return {
        "states": len(states), "pushes": int(sum(len(g) for g in gains)),
        "executed": int(sum(p["status"] not in ("no_plan_approach", "no_plan_descend", "no_plan_push") for s in states for p in s["pushes"])),
        "start_visibility_median": float(np.median([s["start_visibility"] for s in states])),
        "gain_quantiles": {q: float(np.percentile(every, q)) for q in (5, 25, 50, 75, 95)},
        "gain_share": {"> 0": float((every > 0).mean()), ">= 10": float((every >= 10).mean()), ">= 30": float((every >= 30).mean()), "< 0": float((every < 0).mean())},
        "best_mean": float(best.mean()), "mean_mean": float(mean.mean()), "best_median": float(np.median(best)),
        "states_best_at_least_30": float((best >= 30).mean()),
        "reward_best_mean": float(np.mean([r.max() for r in rewards])), "reward_mean_mean": float(np.mean([r.mean() for r in rewards])),
        "repeat_identical": int(sum(bool(s["repeat_identical"]) for s in states)),
        "twins": twins, "objects": objects, "per_state": {"best": best.tolist(), "mean": mean.tolist()},
        "wall_s": float(sum(s["wall_s"] for s in states)),
    }


def _every_object(states: list[dict]) -> dict:
    """Best and mean gain per (state, object) over the drawn pushes, for every object whose gain was not
    0 for every push (an object out of sight before and after every push labels nothing)."""
    best, mean = [], []
    for s in states:
        table = np.array([p["object_gains"] for p in s["pushes"]]) * 100  # (pushes, N)
        for j in range(table.shape[1]):
            column = table[:, j]
            if np.all(column == 0):
                continue  # never moved in sight (e.g. out of view before and after)
            best.append(column.max())
            mean.append(column.mean())
    best, mean = np.array(best), np.array(mean)
    return {"pairs": len(best), "best_mean": float(best.mean()) if len(best) else float("nan"), "mean_mean": float(mean.mean()) if len(mean) else float("nan")}


def write_report(folder: Path, out_md: Path, command: str, commit: str) -> dict:
    """Write the report and its figure from the records in ``folder``; returns the numbers."""
    states = load_states(folder)
    if not states:
        raise FileNotFoundError(f"no measured states in {folder}/states-*.jsonl: run scripts/ceiling.py first")
    n = summarize(states)
    figure = out_md.with_suffix(".png")
    _plot(n, figure)
    t, q, share = n["twins"], n["gain_quantiles"], n["gain_share"]
    lines = [
        "# The push ceiling: many valid pushes tried from each occluded start state",
        "",
        f"Made by `{command}` at commit {commit}; {n['states']} start states (held-out piles of `aer.seeds.CEILING`, 12 YCB",
        f"objects, the target below 50 % visible: median start visibility {n['start_visibility_median']:.2f}), {n['pushes']} drawn valid pushes",
        f"({n['pushes'] // n['states']} a state, {n['executed']} executed), each from an exact restore; {n['wall_s'] / 60:.0f} min of one core.",
        "Gains are the target's visibility gain in points (x 100). What is measured: `aer/evaluation/ceiling.py`.",
        "",
        "## Gains of a uniformly drawn valid push",
        "",
        "| 5th | 25th | median | 75th | 95th percentile | share > 0 | share >= 10 | share >= 30 | share < 0 |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        f"| {q[5]:.1f} | {q[25]:.1f} | {q[50]:.1f} | {q[75]:.1f} | {q[95]:.1f} | {share['> 0']:.0%} | {share['>= 10']:.0%} | {share['>= 30']:.0%} | {share['< 0']:.0%} |",
        "",
        "## Each state's best and mean push",
        "",
        "| per state | best push | mean push | best - mean |",
        "|---|---:|---:|---:|",
        f"| gain, points (mean over states) | {n['best_mean']:.1f} | {n['mean_mean']:.1f} | {n['best_mean'] - n['mean_mean']:.1f} |",
        f"| the paper's push reward, no grasp term (mean over states) | {n['reward_best_mean']:.2f} | {n['reward_mean_mean']:.2f} | {n['reward_best_mean'] - n['reward_mean_mean']:.2f} |",
        "",
        f"Median best gain {n['best_median']:.1f} points; {n['states_best_at_least_30']:.0%} of the states have a push gaining >= 30 points.",
        f"Every object in sight as the target ({n['objects']['pairs']} (state, object) pairs whose visibility some push changed): best push {n['objects']['best_mean']:.1f},",
        f"mean push {n['objects']['mean_mean']:.1f} points.",
        "",
        "## How repeatable a push's gain is",
        "",
        "| the push and its twin | pairs | Spearman | median abs difference, points | mean gain of the push | of its twin |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    names = {"repeat": "a drawn push, from a second restore", "cell": "a drawn push, moved one cell (2 mm)",
             "direction": "a drawn push, turned one direction step (22.5 deg)", "best_cell": "the state's best push, moved one cell"}
    lines += [f"| {names[k]} | {v['pairs']} | {v['spearman']:.2f} | {v['median_abs_diff']:.1f} | {v['mean_of']:.1f} | {v['mean_twin']:.1f} |" for k, v in t.items()]
    lines += [
        "",
        f"A second restore repeated the push bit-identically in {n['repeat_identical']} of {n['states']} states.",
        "",
        f"![best and mean push per state]({figure.name})",
        "",
    ]
    out_md.write_text("\n".join(lines))
    out_md.with_suffix(".json").write_text(json.dumps(n, indent=1) + "\n")
    return n


def _plot(n: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    best, mean = np.array(n["per_state"]["best"]), np.array(n["per_state"]["mean"])
    order = np.argsort(best)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(best[order], label="best of the drawn pushes", marker=".", lw=1)
    ax.plot(mean[order], label="mean drawn push", marker=".", lw=1)
    ax.axhline(0, color="grey", lw=0.5)
    ax.set_xlabel("start state (sorted by its best push)")
    ax.set_ylabel("target visibility gain, points")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
