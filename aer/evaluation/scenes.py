"""Scene sets for evaluation: settled piles whose target visibility lies in a band, saved as scene files
under ``tasks/scenes/<name>``. The shipped sets are registered in :data:`SCENE_SETS` (seeds, size, band,
role); ``scripts/make_scenes.py --scene-set NAME`` makes one, and ``scripts/evaluate.py --scenes NAME``
evaluates on it. Test sets only report; validation sets choose (models, thresholds)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from aer import seeds
from aer.config import check


@dataclass(frozen=True)
class SceneSet:
    """A registered scene set: the first ``count`` piles from ``first_seed`` on whose target starts below
    ``max_visibility`` visible (and at least 1 %)."""

    name: str
    """Its folder under ``tasks/scenes`` and its name for ``scripts/evaluate.py --scenes``."""
    first_seed: int
    count: int
    max_visibility: float
    role: str
    """'test' (report only) or 'validation' (choose)."""
    purpose: str


SCENE_SETS: dict[str, SceneSet] = {s.name: s for s in (
    SceneSet("challenging", seeds.CHALLENGING.first, 6, 0.2, "test", "The paper protocol's challenging scenes (Table 1)."),
    SceneSet("challenging30", seeds.CHALLENGING_30_FIRST, 30, 0.2, "test", "30 challenging scenes: intervals a protocol of 6 cannot give."),
    SceneSet("occluded", seeds.OCCLUDED.first, 100, 0.5, "test", "The occluded split: 100 piles where the push policy matters."),
    SceneSet("occluded_val", seeds.OCCLUDED_VALIDATION_FIRST, 100, 0.5, "validation", "The occluded split's validation twin (model selection)."),
    SceneSet("challenging30_val", seeds.CHALLENGING_30_VALIDATION_FIRST, 30, 0.2, "validation", "The challenging set's validation twin."),
    SceneSet("decisive_val", seeds.DECISIVE_VALIDATION_FIRST, 100, 0.05, "validation",
             "Validation twin of the split where pushes decide (target 1-5 % visible): chooses its push budget and its learner."),
    SceneSet("decisive", seeds.DECISIVE.first, 100, 0.05, "test",
             "The split where pushes decide (issue 37): 100 piles whose target starts 1-5 % visible, run with 2 pushes."),
)}
"""The shipped scene sets by name."""


@dataclass(frozen=True)
class MakeScenesConfig:
    """Which scenes to make and where to write them: a registered set (``scene_set``), or the fields below."""

    scene_set: str = ""
    """A registered set's name (:data:`SCENE_SETS`): its seeds, count and band, written to ``tasks/scenes/<name>``
    (the fields below are then not used); '' makes the set the fields below describe."""
    count: int = 6
    """Scene files to write."""
    first_seed: int = seeds.CHALLENGING.first
    """First reset seed tried (``aer.seeds.CHALLENGING``: apart from the evaluation's random seeds 0..N)."""
    visibility_low: float = 0.01
    """Lowest accepted target visibility (a target with no visible pixel cannot be located by the camera)."""
    visibility_high: float = 0.2
    """Highest accepted target visibility."""
    num_objects: int = 12
    """Objects per pile."""
    asset_set: str = "ycb"
    """'ycb' or 'proxy'."""
    out_dir: Path = Path("tasks/scenes/challenging")
    """Folder for the files (the shipped set lives in tasks/scenes/challenging)."""
    prefix: str = "challenging"
    """File name prefix: <prefix>_<index>_seed<seed>.json."""

    def __post_init__(self):
        check(not self.scene_set or self.scene_set in SCENE_SETS, "scene_set", f"must be '' or one of {', '.join(SCENE_SETS)}, got {self.scene_set!r}")
        check(self.count >= 1, "count", "must be at least 1")
        check(0.0 <= self.visibility_low <= self.visibility_high <= 1.0, "visibility_low", "band must lie in [0, 1]")


def make_scenes(config: MakeScenesConfig) -> Iterator[Path]:
    """Reset the clutter task on seeds from ``config.first_seed`` on and save the first ``config.count``
    piles whose target visibility lies in the band; yields each file as it is written."""
    import gymnasium as gym

    from aer_tasks.envs import TASK_ID
    from aer_tasks.scene_sets import generate_scenes

    config = resolved(config)
    band = (config.visibility_low, config.visibility_high)
    env = gym.make(TASK_ID, num_objects=config.num_objects, asset_set=config.asset_set, target_visibility_range=band)
    try:
        yield from generate_scenes(env, config.count, config.first_seed, band, config.out_dir, config.prefix)
    finally:
        env.close()


def resolved(config: MakeScenesConfig) -> MakeScenesConfig:
    """``config`` with a registered ``scene_set``'s seeds, count, band, folder and prefix filled in."""
    if not config.scene_set:
        return config
    from aer_tasks.scene_sets import SCENES_DIR

    registered = SCENE_SETS[config.scene_set]
    return replace(config, count=registered.count, first_seed=registered.first_seed, visibility_low=0.01, visibility_high=registered.max_visibility,
                   num_objects=12, asset_set="ycb", out_dir=SCENES_DIR / registered.name, prefix=registered.name)
