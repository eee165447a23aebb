"""Make scene files: settled piles whose target visibility lies in a band (default: challenging, < 20 %).

    python scripts/make_scenes.py                                  # the 6 shipped challenging scenes
    python scripts/make_scenes.py --count 20 --first-seed 1000 --out-dir runs/my_scenes --prefix hard
"""

from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from aer.config import check, parse_cli
from aer.preflight import preflight


@dataclass(frozen=True)
class MakeScenesConfig:
    """Which scenes to make and where to write them."""

    count: int = 6
    """Scene files to write."""
    first_seed: int = 100000
    """First reset seed tried (kept apart from the evaluation's random seeds 0..N)."""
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


if __name__ == "__main__":
    config = parse_cli(MakeScenesConfig, description=__doc__)
    preflight(asset_set=config.asset_set)
    import gymnasium as gym

    from aer_tasks.envs import TASK_ID
    from aer_tasks.scene_sets import generate_scenes

    env = gym.make(
        TASK_ID,
        num_objects=config.num_objects,
        asset_set=config.asset_set,
        target_visibility_range=(config.visibility_low, config.visibility_high),
    )
    band = (config.visibility_low, config.visibility_high)
    files = generate_scenes(env, config.count, config.first_seed, band, config.out_dir, config.prefix)
    for path in tqdm(files, total=config.count, desc="scenes", unit="scene"):
        tqdm.write(str(path))
    env.close()
