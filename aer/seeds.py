"""Every seed range the project draws scenes from, named once.

A scene seed fixes a random pile (``AERClutter-v1`` reset with that seed). The ranges below never overlap
(``tests/test_seeds.py``), so no training scene is ever a validation or test scene:

- test ranges only report (Table 1, the challenging scenes): nothing is chosen on them;
- validation ranges choose (models, thresholds, presets);
- training ranges feed the learner; benchmark and soak ranges only time and measure memory.

Use the ranges' ``first`` as defaults (``first_seed: int = seeds.TRAINING.first``) and give each
parallel worker its own slice (``TRAINING.slice(i, n)``), so scenes never repeat across workers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "SeedRange", "ALL", "TABLE1", "CHALLENGING", "TRAINING", "VALIDATION", "SOAK", "PUSH_DATA", "CEILING", "OCCLUDED", "BENCHMARK", "DECISIVE",
    "decision_seed", "range_of",
]


@dataclass(frozen=True)
class SeedRange:
    """The seeds ``first, first + 1, ..., first + count - 1`` and what they are for."""

    name: str
    first: int
    count: int
    role: str
    """'test' (report only), 'validation' (choose), 'training' or 'measurement' (benchmarks, soak)."""
    purpose: str

    @property
    def stop(self) -> int:
        """One past the last seed."""
        return self.first + self.count

    def __contains__(self, seed: int) -> bool:
        return self.first <= seed < self.stop

    def seeds(self, count: int | None = None, offset: int = 0) -> range:
        """``count`` seeds from ``first + offset`` (all of the rest when None); refuses to leave the range."""
        count = self.count - offset if count is None else count
        if offset < 0 or count < 0 or self.first + offset + count > self.stop:
            raise ValueError(f"seeds {self.first + offset}..{self.first + offset + count - 1} leave the {self.name} range {self}")
        return range(self.first + offset, self.first + offset + count)

    def slice(self, index: int, parts: int) -> SeedRange:
        """The ``index``-th of ``parts`` equal, disjoint sub-ranges (one per parallel worker)."""
        if not 0 <= index < parts:
            raise ValueError(f"slice {index} of {parts}: index must be in [0, {parts})")
        size = self.count // parts
        return SeedRange(f"{self.name}[{index}/{parts}]", self.first + index * size, size, self.role, self.purpose)

    def __str__(self) -> str:
        return f"{self.first}-{self.stop - 1}"


TABLE1 = SeedRange("table1", 0, 100_000, "test", "Table 1's random piles (the paper's protocol: seeds 0-99).")
CHALLENGING = SeedRange(
    "challenging", 100_000, 100_000, "test",
    "Searched by scripts/make_scenes.py for piles whose target starts < 20 % visible: the paper protocol's 6 "
    "(tasks/scenes/challenging, from 100000) and the 30 of tasks/scenes/challenging30 (from 101000).",
)
CHALLENGING_30_FIRST = CHALLENGING.first + 1_000
"""First seed searched for the 30 challenging test scenes (``aer.evaluation.scenes.SCENE_SETS['challenging30']``)."""
TRAINING = SeedRange("training", 200_000, 100_000, "training", "Training scenes (scripts/train.py's first_seed).")
VALIDATION = SeedRange(
    "validation", 300_000, 100_000, "validation",
    "Model and preset selection: training's validation rounds (300000-300005), the validation scene sets "
    "(occluded_val from 310000, challenging30_val from 320000) and the validation push data (from 330000: the "
    "learner's model selection, never trained on), the probes that choose the split where pushes decide (from "
    "350000) and that split's validation twin (from 360000). Studies draw their piles from this range too, each "
    "named in its studies/<name>/manifest.json (the place chain's 300200-300799, the teleport check's from 340000).",
)
OCCLUDED_VALIDATION_FIRST = VALIDATION.first + 10_000
"""First seed searched for the occluded validation scenes (``SCENE_SETS['occluded_val']``)."""
CHALLENGING_30_VALIDATION_FIRST = VALIDATION.first + 20_000
"""First seed searched for the challenging validation scenes (``SCENE_SETS['challenging30_val']``)."""
DECISIVE_PROBE_FIRST = VALIDATION.first + 50_000
"""First pile of the probes that choose the preset of the split where pushes decide (denser piles, less visible
targets, a smaller push budget: issue 37), each probe on its own block of piles from here."""
DECISIVE_VALIDATION_FIRST = VALIDATION.first + 60_000
"""First seed searched for the validation twin of the split where pushes decide (100 piles), which also
chooses the learner there; registered before any run on it."""
PUSH_VALIDATION_FIRST = VALIDATION.first + 30_000
"""First pile of the validation push data (``configs/collect_val.yaml``): occluded start states, many pushes
each, that choose the push learner's model and never train it."""
SOAK = SeedRange("soak", 500_000, 100_000, "measurement", "The memory soak's evaluation episodes (python -m studies.soak).")
PUSH_DATA = SeedRange(
    "push_data", 600_000, 100_000, "training",
    "The branching push dataset (scripts/collect_pushes.py): its piles from 600000, each a few decision points; "
    "the on-policy (DAgger) piles from 610000; the collector's benchmark from 690000.",
)
PUSH_ON_POLICY_FIRST = PUSH_DATA.first + 10_000
"""First pile of the on-policy push data (``configs/collect_on_policy.yaml``: each pile continues from the push
FCN's own pick, ``aer.learning.on_policy``), after the 721 piles of ``data/push_data`` and apart from them."""
CEILING = SeedRange(
    "ceiling", 700_000, 100_000, "measurement",
    "Held-out occluded piles (target < 50 % visible): the push ceiling from 700000 (scripts/ceiling.py), the "
    "lookahead's first measurement beside random pushes from 710000.",
)
OCCLUDED = SeedRange(
    "occluded", 800_000, 100_000, "test",
    "The occluded test split (tasks/scenes/occluded: 100 piles whose target starts below 50 % visible), searched "
    "by scripts/make_scenes.py --scene-set occluded.",
)
BENCHMARK = SeedRange(
    "benchmark", 900_000, 100_000, "measurement",
    "Stage benchmarks (scripts/benchmark.py): transition timing from 900000, collection workers from 910000, the Ray "
    "cluster's evaluation episodes from 920000.",
)
DECISIVE = SeedRange(
    "decisive", 1_000_000, 100_000, "test",
    "The test split where pushes decide (issue 37: none below 20 % success, random at most 70 %, the lookahead "
    "20 points above random): its 100 piles are searched from 1000000 with the preset chosen on validation "
    "(DECISIVE_PROBE_FIRST, DECISIVE_VALIDATION_FIRST); registered before any run on it.",
)

ALL: tuple[SeedRange, ...] = (TABLE1, CHALLENGING, TRAINING, VALIDATION, SOAK, PUSH_DATA, CEILING, OCCLUDED, BENCHMARK, DECISIVE)
"""Every registered range, in seed order."""


def decision_seed(pile_seed: int, decision: int) -> int:
    """The planner seed of decision ``decision`` (0, 1, ...: pushes tried so far) of the episode on pile
    ``pile_seed``: the env re-seeds the planner with it before each push, so a push from a saved decision
    point (``aer.episode.branching``) plans exactly as the env's did. A 31-bit integer."""
    return int(np.random.SeedSequence([int(pile_seed), int(decision)]).generate_state(1)[0] >> 1)


def range_of(seed: int) -> SeedRange:
    """The registered range holding ``seed``; ValueError if none does."""
    for seed_range in ALL:
        if seed in seed_range:
            return seed_range
    raise ValueError(f"seed {seed} is in no registered range ({', '.join(f'{r.name} {r}' for r in ALL)}): add one in aer/seeds.py")
