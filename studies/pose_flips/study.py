"""How often the target's pose estimate is turned the wrong way (``studies/pose_flips/report.md``).

On each pile's first top-camera frame (the view the no-push grasp estimates from), the target's pose is
estimated with each of a few estimator settings and compared with the simulator's pose, modulo the
class's geometric symmetries (:func:`aer.vision.pose_error.pose_error`: a box's up/down twin is the colour
test's job and counts as no error here). An estimate more than ``FLIP_DEG`` off is a flip: the place
puts such a target down upside down or turned. Failed estimates (too few points, poor fit) are counted
apart: the grasp then estimates the pose in the cup.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from aer.vision.heightmap import CameraFrame
from aer.vision.pose_error import pose_error
from aer.vision.pose_estimation import PoseEstimationConfig, target_pose
from aer_tasks.poses import sim_pose_matrix

FLIP_DEG = 30.0
"""An estimate further than this from the true pose (modulo symmetries), degrees, is a flip."""


def measure(seeds: range, settings: dict[str, PoseEstimationConfig]) -> list[dict]:
    """One row per pile: seed, target class and, per setting, the estimate's (ok, rotation error deg)."""
    import gymnasium as gym

    from aer.episode.config import EpisodeConfig
    from aer_tasks.envs import TASK_ID

    task_config = EpisodeConfig().task  # the evaluation's piles
    env = gym.make(TASK_ID, config=task_config)
    rows = []
    try:
        for seed in tqdm(seeds, desc="piles", unit="pile"):
            obs, _ = env.reset(seed=seed)
            task = env.unwrapped
            model_id, true = task.model_ids[task.target_index], sim_pose_matrix(task.target.pose)
            frame, seg_id = CameraFrame.from_observation(obs), int(obs["extra"]["target_seg_id"])
            row = {"seed": seed, "model_id": model_id}
            for name, config in settings.items():
                estimate = target_pose(config, frame, seg_id, model_id, task_config.asset_set)
                row[name] = (estimate.ok, pose_error(estimate.matrix, true, model_id, task_config.asset_set)[1] if estimate.ok else None)
            rows.append(row)
    finally:
        env.close()
    return rows


def write_report(rows: list[dict], settings: list[str], command: str, commit: str, path: Path) -> str:
    """Flips and failed estimates per setting and per target class, as Markdown; written to ``path``."""
    classes = sorted({r["model_id"] for r in rows})
    lines = [
        "# Target pose estimate: how often it is turned the wrong way",
        "",
        f"Command: `{command}` (commit `{commit}`). {len(rows)} piles, the target's pose estimated on each pile's first",
        f"top-camera frame. A flip: more than {FLIP_DEG:.0f} deg from the simulator's pose modulo the class's geometric symmetries",
        "(a box's up/down twin is the colour test's job, tested apart). Failed: too few points or a poor fit (the grasp",
        "then estimates in the cup).",
        "",
        "| setting | flips | failed | " + " | ".join(f"{c} flips" for c in classes) + " |",
        "|---|---:|---:|" + "---:|" * len(classes),
    ]
    for name in settings:
        flips = Counter(r["model_id"] for r in rows if r[name][0] and r[name][1] > FLIP_DEG)
        failed = sum(not r[name][0] for r in rows)
        per_class = [f"{flips[c]}/{sum(r['model_id'] == c for r in rows)}" for c in classes]
        lines.append(f"| {name} | {sum(flips.values())}/{len(rows)} | {failed} | " + " | ".join(per_class) + " |")
    flipped = [r for r in rows if any(r[n][0] and r[n][1] > FLIP_DEG for n in settings)]
    lines += ["", "Piles flipped by any setting (rotation error, deg; '-' failed):", "",
              "| seed | class | " + " | ".join(settings) + " |", "|---|---|" + "---:|" * len(settings)]
    for r in flipped:
        lines.append(f"| {r['seed']} | {r['model_id']} | " + " | ".join(f"{r[n][1]:.0f}" if r[n][0] else "-" for n in settings) + " |")
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


def candidate_settings(counts: list[int]) -> dict[str, PoseEstimationConfig]:
    """The default estimator with each number of refined PCA hypotheses in ``counts``."""
    return {f"candidates={n}": replace(PoseEstimationConfig(), candidates=n) for n in counts}
