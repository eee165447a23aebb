"""Scene sets for evaluation: settled piles whose target visibility lies in a band, saved as scene files
(the shipped challenging set, ``tasks/scenes/challenging``, is one). Entry point: ``scripts/make_scenes.py``."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from aer import seeds
from aer.config import check


@dataclass(frozen=True)
class MakeScenesConfig:
    """Which scenes to make and where to write them."""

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
        check(self.count >= 1, "count", "must be at least 1")
        check(0.0 <= self.visibility_low <= self.visibility_high <= 1.0, "visibility_low", "band must lie in [0, 1]")


def make_scenes(config: MakeScenesConfig) -> Iterator[Path]:
    """Reset the clutter task on seeds from ``config.first_seed`` on and save the first ``config.count``
    piles whose target visibility lies in the band; yields each file as it is written."""
    import gymnasium as gym

    from aer_tasks.envs import TASK_ID
    from aer_tasks.scene_sets import generate_scenes

    band = (config.visibility_low, config.visibility_high)
    env = gym.make(TASK_ID, num_objects=config.num_objects, asset_set=config.asset_set, target_visibility_range=band)
    try:
        yield from generate_scenes(env, config.count, config.first_seed, band, config.out_dir, config.prefix)
    finally:
        env.close()
