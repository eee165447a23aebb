"""Time every stage on this machine and write results/benchmarks.md (+ .json).

    python scripts/benchmark.py                 # all sections
    python scripts/benchmark.py --repeats 50
"""

import sys
from dataclasses import dataclass
from pathlib import Path

from aer.config import check, parse_cli
from aer.preflight import preflight


@dataclass(frozen=True)
class BenchmarkConfig:
    """What to time and where to write the report."""

    repeats: int = 30
    """Timed runs per stage (after one warm-up)."""
    transitions: int = 40
    """Push transitions of the training env timed for the transition breakdown and per collection run."""
    workers: tuple[int, ...] = (1, 2)
    """Environment worker processes of TorchRL's multi-process collector to compare."""
    out: Path = Path("results/benchmarks.md")
    """Report path; the JSON goes beside it."""

    def __post_init__(self):
        check(self.repeats >= 3, "repeats", "must be at least 3")
        check(self.transitions >= 3, "transitions", "must be at least 3")
        check(len(self.workers) >= 1 and min(self.workers) >= 1, "workers", "must list worker counts >= 1")


if __name__ == "__main__":
    config = parse_cli(BenchmarkConfig, description=__doc__)
    preflight()
    from aer.diagnostics.benchmark import (
        collection_stages, learning_stages, perception_stages, policy_stages, primitive_stages, transition_stages, write_report,
    )
    from aer_tasks.scene_sets import challenging_scene_paths

    transitions, memory = transition_stages(config.transitions)
    sections = {
        "Perception (one 12-object challenging scene)": perception_stages(challenging_scene_paths()[0], config.repeats),
        "Primitives (a lone sugar box; robot time is simulated)": primitive_stages(max(3, config.repeats // 3)),
        "Push transition (training env: 12 YCB objects, heuristic pushes, one process)": transitions,
        "Policy decision (one observation, 16 x 224 x 224 Q values)": policy_stages(config.repeats),
        "Learning (prioritized replay, DQN loss, Adam)": learning_stages(config.repeats),
        "Parallel collection (TorchRL MultiAsyncCollector, one env per worker process)": collection_stages(config.workers, config.transitions),
    }
    write_report(sections, config.out, "python scripts/benchmark.py " + " ".join(sys.argv[1:]), notes=memory)
    print(config.out.read_text())
