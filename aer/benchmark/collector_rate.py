"""The branching collector's throughput: executed pushes and labelled (push, target) examples a minute,
with 1 and 2 worker processes, and where a push's wall time goes (the benchmark's ``branching`` section).

A rate is counted over the span from the first pile's start to the last pile's end of a collection
run (``started``/``finished`` in the pile records), so process start-up (imports, the first render) is
left out and everything else (resets, saves, grasps, labels) is in.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from aer import seeds
from aer.benchmark.timing import StageTiming
from aer.preflight import cpu_count
from aer.pushdata.collect import CollectConfig, collect
from aer.pushdata.labels import pile_examples
from aer.pushdata.store import load_pile

PUSH_GOAL_PER_MIN = 200
"""Issue 18's goal for executed pushes a minute with 2 workers."""
LABEL_GOAL_PER_MIN = 2000
"""Issue 18's goal for labelled (push, target) examples a minute."""
FIRST_SEED = seeds.PUSH_DATA.first + 90_000
"""The benchmark's piles (the end of the push-data range, far from the dataset's own piles)."""


def collector_rates(folder: Path, change_cells: int = 200) -> dict:
    """Rates and a per-push breakdown of a collected folder's pile records."""
    records = [load_pile(p) for p in sorted(Path(folder, "piles").glob("*.npz"))]
    span_s = max(r.meta["finished"] for r in records) - min(r.meta["started"] for r in records)
    executed = int(sum(r.executed.sum() for r in records))
    examples = sum(len(pile_examples(r, change_cells, "none", None)["action"]) for r in records)
    timing = np.concatenate([r.arrays["push_timing_s"][r.executed] for r in records])
    return {
        "piles": len(records), "span_s": span_s, "executed": executed, "examples": examples,
        "pushes_per_min": 60 * executed / span_s, "examples_per_min": 60 * examples / span_s,
        "push_ms": {name: 1e3 * float(np.mean(timing[:, i])) for i, name in enumerate(("restore", "planning", "primitive", "look"))},
        "pile_overhead_s": float(np.mean([r.meta["wall_s"] - r.arrays["push_wall_s"].sum() for r in records])),
        "robot_s": float(np.mean(np.concatenate([r.arrays["push_sim_time_s"][r.executed] for r in records]))),
    }


def branching_stages(workers: tuple[int, ...], piles_per_worker: int = 2) -> list[StageTiming]:
    """Per worker count, rows of milliseconds per executed push and per labelled example (the rates are
    in the names); goals for the largest count: 200 pushes and 2,000 examples a minute."""
    rows = []
    for k in workers:
        with tempfile.TemporaryDirectory() as tmp:
            config = CollectConfig(out_dir=tmp, first_seed=FIRST_SEED + 1000 * k, piles=k * piles_per_worker, workers=k)
            collect(config, progress=False)
            r = collector_rates(Path(tmp))
        goal = k == max(workers)
        limit = _limit(r, k) if goal else ""
        rows.append(StageTiming(f"{k} worker(s): {r['pushes_per_min']:.0f} executed pushes/min ({r['executed']} over {r['span_s'] / 60:.1f} min)",
                                6e4 / r["pushes_per_min"], 6e4 / r["pushes_per_min"], 6e4 / r["pushes_per_min"], r["executed"],
                                6e4 / PUSH_GOAL_PER_MIN if goal else None, limit=limit))
        rows.append(StageTiming(f"{k} worker(s): {r['examples_per_min']:.0f} labelled (push, target) examples/min",
                                6e4 / r["examples_per_min"], 6e4 / r["examples_per_min"], 6e4 / r["examples_per_min"], r["examples"],
                                6e4 / LABEL_GOAL_PER_MIN if goal else None, limit=limit))
    return rows


def _limit(rates: dict, workers: int) -> str:
    ms = rates["push_ms"]
    total = ms["restore"] + ms["primitive"] + ms["look"]
    return (
        f"a branch takes {total:.0f} ms of wall time on one core: the push primitive {ms['primitive']:.0f} ms (of which planning "
        f"{ms['planning']:.0f} ms, the rest the physics of 12 YCB objects and the arm over {rates['robot_s']:.1f} s of robot time), the look after it "
        f"{ms['look']:.0f} ms (RGB-D render, heightmaps, the alone pictures of the objects that moved, every ROI's change), the exact "
        f"restore {ms['restore']:.0f} ms; each pile adds {rates['pile_overhead_s']:.0f} s (reset, decision-point saves, grasps). "
        f"{workers} workers share {cpu_count()} cores. Labels come from executed pushes, {rates['examples'] / max(rates['executed'], 1):.1f} a push "
        "(the objects whose ROI holds the push's start). Exactness is kept (every branch is the env's push): branches that teleport "
        "the arm's free-space moves cost about a quarter less but label a different push (studies/teleport/report.md), so the "
        "collector does not use them. What would close the gap: more cores (workers scale per process)."
    )
