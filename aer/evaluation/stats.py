"""Rates and means with 95 % intervals, unpaired and paired, for the evaluation's tables, the ceiling and the studies.

- :func:`wilson_interval`: a success rate (Wilson score interval).
- :func:`mean_interval`: a mean (Student-t interval).
- :func:`paired_success_interval` and :func:`mcnemar_p`: a success difference between two methods on the
  same scenes (Newcombe's hybrid score interval, exact McNemar test).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Estimate:
    """A mean (or rate) with its 95 % interval and the number of values behind it."""

    value: float
    low: float
    high: float
    count: int

    def text(self, scale: float = 1.0, unit: str = "", digits: int = 1) -> str:
        if self.count == 0:
            return "n/a"
        return f"{self.value * scale:.{digits}f}{unit} [{self.low * scale:.{digits}f}, {self.high * scale:.{digits}f}]"

    def rate_text(self) -> str:
        """A rate of :func:`wilson_interval` as '25.0 % [4.6, 69.9] (1/4)'."""
        return f"{self.text(100, ' %')} ({round(self.value * self.count) if self.count else 0}/{self.count})"


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> Estimate:
    """Success rate with its Wilson score interval (95 % for z = 1.96); good at small n and rates near 0 or 1."""
    if trials == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    rate = successes / trials
    centre = (rate + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(rate * (1 - rate) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return Estimate(rate, min(rate, max(0.0, centre - half)), max(rate, min(1.0, centre + half)), trials)  # holds the rate despite rounding


def mean_interval(values) -> Estimate:
    """Mean with Student-t 95 % interval (the mean alone when there is one value)."""
    from scipy.stats import t

    values = np.asarray(list(values), np.float64)
    if values.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    mean = float(values.mean())
    if values.size == 1:
        return Estimate(mean, mean, mean, 1)
    half = float(t.ppf(0.975, values.size - 1) * values.std(ddof=1) / math.sqrt(values.size))
    return Estimate(mean, mean - half, mean + half, int(values.size))


def paired_success_interval(both: int, only_method: int, only_baseline: int, neither: int, z: float = 1.96) -> Estimate:
    """Success difference (method minus baseline, a fraction) over paired scenes, with Newcombe's hybrid
    score interval (1998, method 10): each rate's Wilson interval, combined with the correlation of the
    paired outcomes. Counts: scenes both placed, only the method, only the baseline, neither. Unlike an
    interval conditional on the discordant scenes, it does not collapse onto its estimate when those all
    go one way, and it stays inside [-1, 1]."""
    scenes = both + only_method + only_baseline + neither
    if scenes == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    method, baseline = wilson_interval(both + only_method, scenes, z), wilson_interval(both + only_baseline, scenes, z)
    margins = (both + only_method) * (only_baseline + neither) * (both + only_baseline) * (only_method + neither)
    phi = (both * neither - only_method * only_baseline) / math.sqrt(margins) if margins > 0 else 0.0
    below = math.sqrt(max(0.0, (method.value - method.low) ** 2 - 2 * phi * (method.value - method.low) * (baseline.high - baseline.value)
                          + (baseline.high - baseline.value) ** 2))
    above = math.sqrt(max(0.0, (method.high - method.value) ** 2 - 2 * phi * (method.high - method.value) * (baseline.value - baseline.low)
                          + (baseline.value - baseline.low) ** 2))
    difference = method.value - baseline.value
    return Estimate(difference, difference - below, difference + above, scenes)


def mcnemar_p(only_method: int, only_baseline: int) -> float:
    """Two-sided exact McNemar p-value: the binomial test of ``only_method`` of the discordant scenes at 1/2."""
    from scipy.stats import binomtest

    discordant = only_method + only_baseline
    return 1.0 if discordant == 0 else float(binomtest(only_method, discordant, 0.5).pvalue)
