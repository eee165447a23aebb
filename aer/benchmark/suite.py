"""The stage benchmark: what it times (:class:`BenchmarkConfig`), the run (:func:`run_benchmark`) and
its report (``results/benchmarks.md`` and the same numbers as JSON beside it).

Each stage runs ``repeats`` times after one warm-up call; the report gives the median and the spread
(25th-75th percentile) in milliseconds, next to the goal where the issues set one. The stages themselves
are :mod:`aer.benchmark.stages`; the timing, :mod:`aer.benchmark.timing`. Entry point:
``scripts/benchmark.py``.
"""

from __future__ import annotations

import json
import platform
import sys
from dataclasses import dataclass
from pathlib import Path

from aer.benchmark import stages
from aer.benchmark.cluster_rate import cluster_stages
from aer.benchmark.collector_rate import branching_stages
from aer.benchmark.timing import StageTiming
from aer.benchmark.vpg_baseline import MISSING_TORCHVISION, torchvision_available
from aer.config import check
from aer.preflight import cpu_count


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
    branching_piles: int = 4
    """Piles per worker of each branching-collector run (about two minutes each on this machine; with 2 a
    run's span ended with one worker idle, and the 2-worker rate was 69 in one run and 77 in another)."""
    cluster_episodes: int = 12
    """Episodes (the random-push baseline on random piles) on each Ray cluster size of the ``cluster`` section (with 4,
    one long episode left a node idle and the speed-up was 1.22x)."""
    cluster_piles: int = 8
    """Piles of the branching collector on each Ray cluster size of the ``cluster`` section."""
    sections: tuple[str, ...] = ()
    """Time only these sections (of perception, primitives, transition, policy, learning, collection, branching, cluster) and
    keep the others' rows from the report's existing JSON; empty: time every section."""

    def __post_init__(self):
        check(self.repeats >= 3, "repeats", "must be at least 3")
        check(self.transitions >= 3, "transitions", "must be at least 3")
        check(self.cluster_episodes >= 1 and self.cluster_piles >= 1, "cluster_episodes", "cluster_episodes and cluster_piles must be >= 1")
        check(len(self.workers) >= 1 and min(self.workers) >= 1, "workers", "must list worker counts >= 1")
        unknown = set(self.sections) - set(SECTIONS)
        check(not unknown, "sections", f"unknown {sorted(unknown)}; known: {list(SECTIONS)}")


SECTIONS = {
    "perception": "Perception (one 12-object challenging scene)",
    "primitives": "Primitives (a lone sugar box; robot time is simulated)",
    "transition": "Push transition (training env: 12 YCB objects, heuristic pushes, one process)",
    "policy": "Policy decision (one observation, 16 x 224 x 224 Q values)",
    "learning": "Learning (prioritized replay, DQN loss, Adam)",
    "collection": "Parallel collection (TorchRL MultiAsyncCollector, one env per worker process)",
    "branching": "Branching collector (aer.pushdata.collect: pushes tried from saved states, every object labelled)",
    "cluster": "Ray cluster on loopback (aer.jobs: 1 vs 2 nodes of one CPU; evaluation and collection)",
}
"""Short name (for ``--sections``) -> heading of each section of the report, in report order."""


def run_benchmark(config: BenchmarkConfig, command: str) -> None:
    """Time the chosen sections and write the report to ``config.out``; ``command``: the command line, for the report."""
    from aer_tasks.scene_sets import challenging_scene_paths

    chosen = config.sections or tuple(SECTIONS)
    if "policy" in chosen and not torchvision_available():
        print(f"note: the VPG-style DenseNet-121 baseline is {MISSING_TORCHVISION}", file=sys.stderr)
    sections, notes = _previous_report(config.out) if config.sections else ({}, {})
    timers = {
        "perception": lambda: stages.perception_stages(challenging_scene_paths()[0], config.repeats),
        "primitives": lambda: stages.primitive_stages(max(3, config.repeats // 3)),
        "policy": lambda: stages.policy_stages(config.repeats),
        "learning": lambda: stages.learning_stages(config.repeats),
        "collection": lambda: stages.collection_stages(config.workers, config.transitions),
        "branching": lambda: branching_stages(config.workers, config.branching_piles),
        "cluster": lambda: cluster_stages(config.cluster_episodes, config.cluster_piles),
    }
    for key in chosen:
        if key == "transition":
            sections[SECTIONS[key]], memory = stages.transition_stages(config.transitions)
            notes.update(memory)
        else:
            sections[SECTIONS[key]] = timers[key]()
    if "policy" in chosen and not torchvision_available():
        notes["VPG-style DenseNet-121 baseline"] = MISSING_TORCHVISION
    ordered = {SECTIONS[key]: sections[SECTIONS[key]] for key in SECTIONS if SECTIONS[key] in sections}
    write_report(ordered, config.out, command, notes=notes, only=config.sections)


def _previous_report(out_md: Path) -> tuple[dict[str, list[StageTiming]], dict]:
    """The sections and notes of the report's JSON at ``out_md``'s side (empty when there is none)."""
    path = out_md.with_suffix(".json")
    if not path.is_file():
        return {}, {}
    data = json.loads(path.read_text())
    notes = data.pop("notes", {})
    fields = set(StageTiming.__dataclass_fields__)
    return {section: [StageTiming(**{k: v for k, v in row.items() if k in fields}) for row in rows] for section, rows in data.items()}, notes


def write_report(
    sections: dict[str, list[StageTiming]], out_md: Path, command: str, notes: dict | None = None, only: tuple[str, ...] = ()
) -> None:
    """Write ``out_md`` (Markdown table per section, then ``notes`` as a list) and the same numbers as JSON beside it;
    ``only``: the sections ``command`` timed, when it did not time them all."""
    lines = [
        "# Benchmarks",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {cpu_count()} CPU cores, Python {platform.python_version()}.",
        f"Made by `{command}`"
        + (f" (the {', '.join(only)} section(s); the others are kept from the report before it)" if only else "")
        + "; median and 25-75th percentile of repeated runs after one warm-up, milliseconds.",
        "",
    ]
    for section, rows in sections.items():
        lines += [f"## {section}", "", "| stage | median ms (x for ratios) | p25-p75 | runs | goal | verdict |", "|---|---:|---:|---:|---:|---|"]
        for s in rows:
            goal = "" if s.goal_ms is None else f"{s.goal_ms:g}"
            digits = 2 if s.higher_is_better else 1  # ratios: 1.59x is not 1.6x
            lines.append(f"| {s.name} | {s.median_ms:.{digits}f} | {s.p25_ms:.{digits}f}-{s.p75_ms:.{digits}f} | {s.repeats} | {goal} | {s.verdict} |")
        lines.append("")
    unmet = [s for rows in sections.values() for s in rows if s.verdict == "NOT met"]
    if unmet:
        lines += ["## Goals not met, and what limits them", ""] + [f"- **{s.name}**: {s.limit or 'no breakdown measured.'}" for s in unmet] + [""]
    if notes:
        lines += ["## Memory and other measures", ""] + [f"- {key}: {value:.0f}" if isinstance(value, float) else f"- {key}: {value}" for key, value in notes.items()] + [""]
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_md.write_text("\n".join(lines))
    data = {section: [s.__dict__ | {"verdict": s.verdict} for s in rows] for section, rows in sections.items()}
    data["notes"] = notes or {}
    out_md.with_suffix(".json").write_text(json.dumps(data, indent=1))
