"""The demo: check the machine, build a clutter scene, try to pick the target and place it in its goal
pose (the no-push baseline for now), and write a video, the camera images and a summary.

Grows with the project: with the learned policy it will push before grasping.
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

    seed: int = 5
    """Reset seed of the scene."""
    asset_set: str = "ycb"
    """'ycb' (meshes from the YCB set) or 'proxy' (boxes and cylinders, no files needed)."""
    num_objects: int = 12
    """Objects in the pile."""
    video_every: int = 5
    """Render a video frame every this many control steps (20 per simulated second)."""
    runs_root: Path = Path("runs")
    """Where the run folder is created."""

    def __post_init__(self):
        check(self.asset_set in ("ycb", "proxy"), "asset_set", f"must be 'ycb' or 'proxy', got {self.asset_set!r}")
        check(self.num_objects >= 1, "num_objects", f"must be at least 1, got {self.num_objects}")
        check(self.video_every >= 1, "video_every", "must be at least 1")


def run_demo(config: DemoConfig) -> Path:
    """Run the demo; returns the run folder (``episode.mp4``, ``top_rgb.png``, ``overview.png``, ``summary.json``)."""
    preflight(asset_set=config.asset_set)
    import cv2
    import gymnasium as gym
    import numpy as np

    from aer.grasp import GraspConfig, grasp
    from aer.heightmap import CameraFrame
    from aer.motion import SuctionMotionPlanner
    from aer.place import PlaceConfig, place
    from aer.pose_estimation import PoseEstimationConfig, target_pose
    from aer.video import FrameRecorder
    from aer_tasks.envs import TASK_ID

    run_dir = make_run_dir("demo", config.seed, config, root=config.runs_root)
    start = time.perf_counter()
    env = gym.make(TASK_ID, asset_set=config.asset_set, num_objects=config.num_objects, render_mode="rgb_array")
    obs, info = env.reset(seed=config.seed)
    task = env.unwrapped
    cv2.imwrite(str(run_dir / "top_rgb.png"), obs["sensor_data"]["top_camera"]["rgb"][0].numpy()[..., ::-1])
    cv2.imwrite(str(run_dir / "overview.png"), env.render()[0].numpy()[..., ::-1])
    planner = SuctionMotionPlanner(env)
    planner.on_step = recorder = FrameRecorder(task, every=config.video_every)
    recorder.capture()
    frame, target_id = CameraFrame.from_observation(obs), int(obs["extra"]["target_seg_id"])
    estimate = target_pose(PoseEstimationConfig(), frame, target_id, task.model_ids[task.target_index], config.asset_set)
    picked = grasp(planner, frame=frame, target_id=target_id, target_index=task.target_index, config=GraspConfig(),
                   rng=np.random.default_rng(config.seed), object_pose=estimate.matrix if estimate.ok else None)
    placed = None
    if picked.ok and picked.tcp_in_object is not None:
        placed = place(planner, config=PlaceConfig(), grasp_in_object=picked.tcp_in_object)
    recorder.capture()
    recorder.write(run_dir / "episode.mp4")
    final = task.evaluate()
    summary = {
        "seed": config.seed,
        "objects": list(task.model_ids),
        "target": task.model_ids[task.target_index],
        "target_visibility": round(float(info["target_visibility"]), 4),
        "grasp": picked.status,
        "place": None if placed is None else placed.status,
        "success": bool(final["success"]),
        "robot_time_s": round(picked.sim_time_s + (placed.sim_time_s if placed else 0.0), 2),
        "wall_time_s": round(time.perf_counter() - start, 2),
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    env.close()
    log.info("demo summary: %s", summary)
    return run_dir

