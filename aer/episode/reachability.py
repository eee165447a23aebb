"""Where a vertical cup reaches: (448, 448) bool maps over the workspace grid at given heights, from the
planner's IK, computed once per robot description and set of heights and cached on disk; and the map of
cells a push may start or end at (reached at push height and at the heights above it the push passes through).

The maps are a function of the robot, the grid, the heights and the stride alone. IK's random restarts draw
from the C library's ``rand()``; the maps' draws start from ``REACH_SEED``, its state in a fresh process, and
run through the heights in order. That is how a fresh evaluation process built them before they were
seeded: the seeded build equals, cell for cell, the maps cached on the machine that made the records. Unseeded,
a process that had drawn before built other maps (1-3 % of the cells, near the edge of reach, differed),
so its action masks and episodes differed: CI's run of the behaviour check did.
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

import numpy as np
from tqdm import tqdm

from aer import geometry
from aer.skills.motion import cup_down_pose, make_planner
from aer.skills.planner_seed import seed_planner_rng
from aer.skills.push import PushConfig
from aer_tasks.agent import PandaSuction, cache_dir, resolved_urdf_path
from aer_tasks.layout import ROBOT_BASE_XYZ

YAWS = (0.0, np.pi / 2)
"""Cup yaws tried per cell (the cup is round: any one that works will do), radians."""
REACH_SEED = 1
"""Seed of the planner's random sources when the maps are built: ``rand()``'s state in a fresh process."""


def push_reach_map(push: PushConfig, stride: int = 8) -> np.ndarray:
    """(448, 448) bool: the vertical cup reaches each cell at push height and at the pre-push and lift
    heights above it, so a push may start or end there (the approach comes down from above the start, the
    lift goes up from the end). With the push height alone, pushes starting near the base passed the mask
    and then had no IK for their approach pose."""
    return np.logical_and.reduce(reachability_maps(push_heights(push), stride))


def push_heights(push: PushConfig) -> tuple[float, ...]:
    """The TCP heights a push passes through with the cup vertical, lowest first, metres: the push itself,
    the pre-push pose above its start and the lift above its end."""
    return tuple(sorted({push.height_m, push.height_m + push.approach_clearance_m, push.height_m + push.lift_m}))


def reachability_maps(heights_m: tuple[float, ...], stride: int = 8, use_cache: bool = True) -> np.ndarray:
    """(H, 448, 448) bool: the TCP reaches (x, y, height) of each cell with the cup vertical, for each of
    ``heights_m`` (metres), built in that order from ``REACH_SEED``.

    IK runs on every ``stride``-th cell centre (``stride`` * 2 mm apart) and each cell takes its nearest
    sample's answer. Cached in ``cache_dir()/reach_<hash>.npy``, keyed by the URDF (its mesh file names,
    not where they are installed), the base position, the grid, the heights, the stride and ``REACH_SEED``.
    """
    path = _cache_path(heights_m, stride)
    if use_cache and path.is_file():
        return np.load(path)
    seed_planner_rng(REACH_SEED)
    coarse = [_solve_coarse(height, stride) for height in heights_m]
    maps = np.stack([np.repeat(np.repeat(c, stride, 0), stride, 1)[: geometry.GRID, : geometry.GRID] for c in coarse])
    if use_cache:
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp.npy")
        np.save(tmp, maps)
        tmp.replace(path)
    return maps


def _solve_coarse(push_height_m: float, stride: int) -> np.ndarray:
    planner = make_planner()
    rows = np.arange(stride / 2 - 0.5, geometry.GRID, stride)
    coarse = np.zeros((rows.size, rows.size), bool)
    seed = PandaSuction.keyframes["rest"].qpos
    for i in tqdm(range(rows.size), desc="reachability map (IK, once)", unit="row", leave=False):
        cols = range(rows.size) if i % 2 == 0 else reversed(range(rows.size))  # snake: warm starts stay close
        for j in cols:
            xy = geometry.cell_to_world([rows[i], rows[j]])
            qpos = _reach(planner, np.array([*xy, push_height_m]), seed)
            if qpos is not None:
                coarse[i, j], seed = True, qpos
    return coarse


def _reach(planner, position_world: np.ndarray, seed: np.ndarray) -> np.ndarray | None:
    for yaw in YAWS:
        status, result = planner.IK(cup_down_pose(position_world, yaw), seed, n_init_qpos=2)
        if status == "Success":
            return np.asarray(result[0])
    return None


def _cache_path(heights_m: tuple[float, ...], stride: int) -> Path:
    urdf = re.sub(r'filename="[^"]*/', 'filename="', resolved_urdf_path().read_text())  # mesh paths: relative to the install
    heights = ",".join(f"{h:.4f}" for h in heights_m)
    key = f"{urdf}|{ROBOT_BASE_XYZ}|{geometry.X_MIN},{geometry.Y_MIN},{geometry.CELL_M}|{heights}|{stride}|seed {REACH_SEED}"
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"reach_{digest}.npy"
