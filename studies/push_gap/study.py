"""Where does the learned push fall short of the simulator lookahead's? Per scene, from one evaluation per method.

Both policies push first on every pile of these splits, so their first pushes start from the same state and their
gains (``push_gains[0]``: visibility after minus before, a fraction) compare push against push on that state. The
report says how the shortfall spreads over the piles: whether it is a little on every pile, or much on a few.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from aer.evaluation.stats import mean_interval

CLOSE = 0.05
"""A first push within this of the lookahead's gain (a fraction: 5 points) matches it; one gaining less than this gains little."""
WORST_SHARE = 0.2
"""The report gives the share of the whole shortfall held by this fraction of the piles, the worst first."""


def first_gains(path: Path) -> tuple[dict[str, float], set[str]]:
    """Each scene's first-push gain (a fraction) from one JSONL of evaluation records, by scene file name (scenes
    whose episode did not push are left out), and the commits the records name."""
    records = [json.loads(line) for line in path.read_text().splitlines()]
    return {Path(r["scene_file"]).name: r["push_gains"][0] for r in records if r.get("push_gains")}, {r.get("commit", "?") for r in records}


def shortfall(learned: dict[str, float], lookahead: dict[str, float], baseline: dict[str, float]) -> dict:
    """The learned first push against the lookahead's and the baseline's on the scenes all three pushed: ``scenes``,
    the ``mean`` first-push gain of each (Estimates), ``closed`` (the fraction of the baseline-to-lookahead gap the
    learned push closes), ``matched`` (piles within :data:`CLOSE` of the lookahead or above), ``little`` and
    ``negative`` (piles where the learned push gains under :data:`CLOSE` / under 0), ``worst_share`` (the part
    of the summed shortfall, lookahead minus learned, held by the ``worst`` :data:`WORST_SHARE` of the piles) and
    ``worst_mean`` (the learned and lookahead first-push gains on those piles)."""
    scenes = sorted(set(learned) & set(lookahead) & set(baseline))
    a, k, b = (np.array([gains[s] for s in scenes]) for gains in (learned, lookahead, baseline))
    order = np.argsort(a - k, kind="stable")  # the furthest below the lookahead first
    short = (k - a)[order]
    worst = max(1, round(WORST_SHARE * len(scenes)))
    return {"scenes": len(scenes), "mean": {name: mean_interval(g) for name, g in (("learned", a), ("lookahead", k), ("baseline", b))},
            "closed": float((a.mean() - b.mean()) / (k.mean() - b.mean())), "matched": int(np.sum(a >= k - CLOSE)),
            "little": int(np.sum(a < CLOSE)), "little_lookahead": int(np.sum(k < CLOSE)), "little_baseline": int(np.sum(b < CLOSE)),
            "negative": int(np.sum(a < 0)), "worst": worst, "worst_share": float(short[:worst].sum() / short.sum()),
            "worst_mean": {"learned": float(a[order[:worst]].mean()), "lookahead": float(k[order[:worst]].mean())}}


def report(splits: list[tuple[Path, str]], command: str) -> str:
    """Markdown: one row per (evaluation folder, scene-set label), learned against ``lookahead`` and ``random``."""
    lines = [f"Made by `{command}`. First pushes only, on the scenes all three methods pushed; gains in visibility points.", "",
             "| records | scenes | random | learned | lookahead | gap closed | learned within 5 pts of lookahead | learned gains < 5 pts (of them < 0); lookahead, random | "
             f"shortfall held by the worst {100 * WORST_SHARE:.0f} % of piles | learned, lookahead on them | commits (random, learned, lookahead) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for eval_dir, label in splits:
        runs = {m: first_gains(eval_dir / f"{m}__{label}.jsonl") for m in ("random", "learned", "lookahead")}
        s = shortfall(runs["learned"][0], runs["lookahead"][0], runs["random"][0])
        commits = ", ".join("/".join(sorted(c)) for _, c in runs.values())
        means = [s["mean"][m].text(100, "", 1) for m in ("baseline", "learned", "lookahead")]
        lines.append(f"| `{eval_dir}` ({label}) | {s['scenes']} | " + " | ".join(means) + f" | {100 * s['closed']:.0f} % | {s['matched']} "
                     f"| {s['little']} ({s['negative']}); {s['little_lookahead']}, {s['little_baseline']} | {100 * s['worst_share']:.0f} % ({s['worst']} piles) "
                     f"| {100 * s['worst_mean']['learned']:.1f}, {100 * s['worst_mean']['lookahead']:.1f} | {commits} |")
    return "\n".join(lines) + "\n"
