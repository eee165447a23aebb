"""The demo: check the machine, build a clutter scene, and write what the cameras see plus a summary.

Grows with the project: it will run a whole AE-Reorient episode with the shipped checkpoint.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

from aer.config import check
from aer.preflight import preflight
from aer.rundir import make_run_dir

log = logging.getLogger("aer.demo")


@dataclass(frozen=True)
class DemoConfig:
    """What the demo builds and where it writes."""

    seed: int = 0
    """Reset seed of the scene."""
    asset_set: str = "ycb"
    """'ycb' (meshes from the YCB set) or 'proxy' (boxes and cylinders, no files needed)."""
    num_objects: int = 12
    """Objects in the pile."""
    runs_root: Path = Path("runs")
    """Where the run folder is created."""

    def __post_init__(self):
        check(self.asset_set in ("ycb", "proxy"), "asset_set", f"must be 'ycb' or 'proxy', got {self.asset_set!r}")
        check(self.num_objects >= 1, "num_objects", f"must be at least 1, got {self.num_objects}")


def run_demo(config: DemoConfig) -> Path:
    """Run the demo; returns the run folder holding ``top_rgb.png``, ``overview.png``, ``summary.json``."""
    preflight(asset_set=config.asset_set)
    import cv2
    import gymnasium as gym

    from aer_tasks.envs import TASK_ID

    run_dir = make_run_dir("demo", config.seed, config, root=config.runs_root)
    start = time.perf_counter()
    env = gym.make(TASK_ID, asset_set=config.asset_set, num_objects=config.num_objects, render_mode="rgb_array")
    obs, info = env.reset(seed=config.seed)
    task = env.unwrapped
    top_rgb = obs["sensor_data"]["top_camera"]["rgb"][0].numpy()
    cv2.imwrite(str(run_dir / "top_rgb.png"), top_rgb[..., ::-1])
    cv2.imwrite(str(run_dir / "overview.png"), env.render()[0].numpy()[..., ::-1])
    summary = {
        "seed": config.seed,
        "objects": list(task.model_ids),
        "target": task.model_ids[task.target_index],
        "target_visibility": round(float(info["target_visibility"]), 4),
        "wall_time_s": round(time.perf_counter() - start, 2),
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    env.close()
    log.info("demo summary: %s", summary)
    return run_dir
