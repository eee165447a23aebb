"""Timing and memory measures for the benchmarks: a stage's wall time over repeated runs
(:class:`StageTiming`), and a process's resident memory from Linux ``/proc``.

Each stage runs ``repeats`` times after one warm-up call; a timing keeps the median and the spread
(25th-75th percentile) in milliseconds, next to the goal where the issues set one.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class StageTiming:
    """Wall time of one stage over repeated runs."""

    name: str
    median_ms: float
    p25_ms: float
    p75_ms: float
    repeats: int
    goal_ms: float | None = None
    """The goal, if one is set; None otherwise."""
    higher_is_better: bool = False
    """A ratio row (speed-up, x): the goal is a floor, not a ceiling."""
    limit: str = ""
    """What keeps the stage from its goal, from the measured breakdown (reported when the goal is not met)."""

    @property
    def verdict(self) -> str:
        if self.goal_ms is None:
            return ""
        met = self.median_ms >= self.goal_ms if self.higher_is_better else self.median_ms <= self.goal_ms
        return "met" if met else "NOT met"


def time_stage(name: str, fn: Callable[[], object], repeats: int, goal_ms: float | None = None) -> StageTiming:
    """Run ``fn`` once to warm up, then ``repeats`` times; return its timing."""
    fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - start) * 1e3)
    return summarize(name, samples, goal_ms)


def summarize(name: str, samples_ms: list[float], goal_ms: float | None = None) -> StageTiming:
    """Median and quartiles of measured samples (milliseconds)."""
    p25, median, p75 = np.percentile(samples_ms, [25, 50, 75])
    return StageTiming(name, float(median), float(p25), float(p75), len(samples_ms), goal_ms)


def memory_mib(pid: int) -> dict[str, float]:
    """Resident memory of process ``pid``, MiB (Linux ``/proc``): total, anonymous (heap: where leaks show)
    and file-backed (mapped files, e.g. the replay buffer's memory-mapped storage); empty once it is gone."""
    try:
        lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return {}
    fields = {line.split(":")[0]: line.split()[1] for line in lines if line.startswith(("VmRSS", "RssAnon", "RssFile"))}
    return {"rss": int(fields.get("VmRSS", 0)) / 1024, "anon": int(fields.get("RssAnon", 0)) / 1024, "file": int(fields.get("RssFile", 0)) / 1024}


def rss_mib() -> float:
    """This process's resident memory, MiB."""
    return memory_mib(os.getpid()).get("rss", float("nan"))
