"""Evaluation and push collection on a Ray cluster of 1 node and of 2 nodes on this machine (one CPU each,
on loopback: :class:`aer.benchmark.loopback.LoopbackCluster`): episodes and labelled (push, target) examples
a minute, and the speed-up of the second node (the benchmark's ``cluster`` section).

Both cluster sizes run the same work: ``episodes`` episodes of the random-push baseline on the paper's random
piles, and ``piles`` benchmark piles of the branching collector. A rate is counted over the driver's wall
time from the call to its return, so everything a user waits for is in it: connecting, each job's fresh
process (imports, env, first render), the episodes or piles, the records written.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from aer import seeds
from aer.benchmark.collector_rate import FIRST_SEED, collector_rates
from aer.benchmark.loopback import LoopbackCluster
from aer.benchmark.timing import StageTiming
from aer.jobs import BackendConfig
from aer.pushdata.store import load_pile

SPEED_UP_GOAL = 1.7
"""Issue 38's floor for 2 nodes over 1 (one CPU each)."""
EPISODE_SEED = seeds.BENCHMARK.first + 20_000
"""First seed of the evaluation's random piles."""
PILE_SEED = FIRST_SEED + 5000
"""First seed of the collection's piles (the end of the push-data range, as the collector benchmark's)."""


def cluster_stages(episodes: int, piles: int) -> list[StageTiming]:
    """Rows of milliseconds per episode and per labelled example (the rates are in the names) for 1 and 2
    nodes, then the two speed-ups (goal >= 1.7x)."""
    rates: dict[int, dict] = {}
    with LoopbackCluster(workers=0) as cluster:
        for nodes in (1, 2):
            if nodes == 2:
                cluster.add_worker()
            rates[nodes] = _rates(BackendConfig(kind="ray", address=cluster.address), episodes, piles)
    rows = []
    for nodes, r in rates.items():
        per_episode, per_example = 6e4 / r["episodes_per_min"], 6e4 / r["examples_per_min"]
        rows.append(StageTiming(f"{nodes} node(s): {r['episodes_per_min']:.2f} episodes/min ({episodes} in {r['eval_s'] / 60:.1f} min)",
                                per_episode, per_episode, per_episode, episodes))
        rows.append(StageTiming(f"{nodes} node(s): {r['examples_per_min']:.0f} labelled (push, target) examples/min "
                                f"({r['examples']} from {piles} piles in {r['collect_s'] / 60:.1f} min)",
                                per_example, per_example, per_example, r["examples"]))
    for what, key in (("episodes", "episodes_per_min"), ("labelled examples", "examples_per_min")):
        ratio = rates[2][key] / rates[1][key]
        rows.append(StageTiming(f"speed-up 2 nodes / 1, {what} (x, goal >= {SPEED_UP_GOAL}x)", ratio, ratio, ratio, 1, SPEED_UP_GOAL,
                                higher_is_better=True, limit=_limit(rates, episodes, piles)))
    return rows


def _rates(backend: BackendConfig, episodes: int, piles: int) -> dict:
    """One evaluation and one collection run on ``backend``: wall times (s), examples and rates a minute."""
    from aer.evaluation.runner import EvalConfig, evaluate
    from aer.pushdata.collect import CollectConfig, collect

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        evaluate(EvalConfig(method="random", scenes="random", episodes=episodes, first_seed=EPISODE_SEED, backend=backend, out_dir=Path(tmp, "eval")), progress=False)
        eval_s = time.perf_counter() - start
        start = time.perf_counter()
        collect(CollectConfig(out_dir=str(Path(tmp, "piles")), first_seed=PILE_SEED, piles=piles, backend=backend), progress=False)
        collect_s = time.perf_counter() - start
        examples = collector_rates(Path(tmp, "piles"))["examples"]
        pile_s = sum(load_pile(p).meta["wall_s"] for p in Path(tmp, "piles", "piles").glob("*.npz"))
    return {"eval_s": eval_s, "collect_s": collect_s, "examples": examples, "pile_s": pile_s,
            "episodes_per_min": 60 * episodes / eval_s, "examples_per_min": 60 * examples / collect_s}


def _limit(rates: dict, episodes: int, piles: int) -> str:
    return (
        f"the same {episodes} episodes and {piles} piles on each cluster size, one job a CPU at a time: with fewer jobs than twice the "
        "nodes, the last job's node waits alone at the end; each job also pays its fresh process (imports, the env, the first "
        f"render) on its node. Wall times: 1 node {rates[1]['eval_s']:.0f} s + {rates[1]['collect_s']:.0f} s, "
        f"2 nodes {rates[2]['eval_s']:.0f} s + {rates[2]['collect_s']:.0f} s (evaluation + collection). On 1 node a pile took "
        f"{rates[1]['collect_s'] / piles:.0f} s, of which {rates[1]['pile_s'] / piles:.0f} s inside the pile (collect_pile) and the rest its "
        "fresh process around it."
    )
