"""The world's fixed layout: where the table, the robot, the workspace, the camera and the goal pad are.

World frame: origin at the robot base on the table surface, +x away from the robot across the table,
+z up, table top at z = 0. Every other module (the task, perception's geometry, the skills) takes these
numbers from here.

The robot base sits at the middle of the workspace's near edge, 10 cm behind it: the base link's front
(x = 0.072 m) then stays out of the top camera's view. The pile is centred 10 cm nearer the robot than the
workspace centre: a vertical cup reaches the table only up to ~0.75 m from the base (measured with the
planner's IK), so the pile stays reachable; the action mask's reachability map covers the ROI's far parts.
"""

from __future__ import annotations

import functools

import numpy as np

WORKSPACE_SIZE_M = 0.896
"""Side of the square workspace on the table (the heightmap's extent: 448 cells x 2 mm), metres."""
WORKSPACE_CENTER_XY = (0.55, 0.0)
"""Centre of the workspace in the world frame, metres."""
WORKSPACE_BOUNDS = np.array(
    [
        [WORKSPACE_CENTER_XY[0] - WORKSPACE_SIZE_M / 2, WORKSPACE_CENTER_XY[0] + WORKSPACE_SIZE_M / 2],
        [WORKSPACE_CENTER_XY[1] - WORKSPACE_SIZE_M / 2, WORKSPACE_CENTER_XY[1] + WORKSPACE_SIZE_M / 2],
    ]
)
"""(2, 2) float64: [[x_min, x_max], [y_min, y_max]] of the workspace, metres."""

ROBOT_BASE_XYZ = (0.0, 0.0, 0.0)
"""Robot base position in the world frame, metres (base faces +x)."""

TABLE_HALF_SIZE = (0.65, 0.70, 0.025)
"""Half extents of the table top box (x, y, thickness), metres; it covers the camera's whole view."""
TABLE_CENTER_XY = (0.45, 0.0)
"""Centre of the table top in the world frame, metres (the robot base stands on its near part)."""
FLOOR_Z = -0.80
"""Height of the floor below the table, metres; objects not in the scene are parked on it, far away."""

CAMERA_EYE = (0.55, 0.0, 1.0)
"""Top-down camera position, metres: 1 m above the workspace centre, looking straight down."""
CAMERA_UP = (1.0, 0.0, 0.0)
"""Camera 'up' direction (image top points along +x); the default up is degenerate for a vertical view."""
CAMERA_WIDTH, CAMERA_HEIGHT = 640, 480
"""Top camera resolution, pixels."""
CAMERA_FOVY_RAD = float(np.deg2rad(50.0))
"""Vertical field of view, radians: at 1 m it spans 0.93 m of table along x (the 480-pixel axis)."""

_VIEW_HALF_X_M = CAMERA_EYE[2] * np.tan(CAMERA_FOVY_RAD / 2)
CAMERA_VIEW_BOUNDS = np.array(
    [
        [CAMERA_EYE[0] - _VIEW_HALF_X_M, CAMERA_EYE[0] + _VIEW_HALF_X_M],
        [CAMERA_EYE[1] - _VIEW_HALF_X_M * CAMERA_WIDTH / CAMERA_HEIGHT, CAMERA_EYE[1] + _VIEW_HALF_X_M * CAMERA_WIDTH / CAMERA_HEIGHT],
    ]
)
"""(2, 2) float64: [[x_min, x_max], [y_min, y_max]] of the table the top camera sees, metres (0.93 m x 1.24 m:
wider than the workspace along y, the goal pad included)."""

PILE_CENTER_XY = (0.45, 0.0)
"""Centre of the area objects are dropped over, metres."""
CUP_DOWN_REACH_M = 0.75
"""How far from the base (horizontally) a vertical cup reaches the table top, metres (the planner's IK)."""
GOAL_PAD_XY = (0.30, -0.56)
"""Default goal spot (a marked pad beside the pile, reachable with a vertical cup), metres."""

ROBOT_BASE_FOOTPRINT = ((-0.20, 0.10), (-0.125, 0.125))
"""[[x_min, x_max], [y_min, y_max]] of the table top under the robot's base (link 0 spans x -0.154..0.072 and
y +-0.095 around it), with 3 cm to spare, metres."""


@functools.cache
def table_top_points(step_m: float) -> np.ndarray:
    """(N, 3) float64 world points on a ``step_m`` grid over the table top, metres, half a step below it (their
    ``step_m`` voxels end at z = 0), less the robot base's footprint (read-only). The motion planner adds them
    to its obstacles: the camera does not see the table beside the base nor under the arm, and a wrist lowered
    there at an intermediate release hit it (link 6 on the table at x = -0.05..0.13 m, every release
    blocked)."""
    (cx, cy), (hx, hy) = TABLE_CENTER_XY, TABLE_HALF_SIZE[:2]
    xs, ys = np.arange(cx - hx, cx + hx + 1e-9, step_m), np.arange(cy - hy, cy + hy + 1e-9, step_m)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    (x0, x1), (y0, y1) = ROBOT_BASE_FOOTPRINT
    under_base = (grid[:, 0] >= x0) & (grid[:, 0] <= x1) & (grid[:, 1] >= y0) & (grid[:, 1] <= y1)
    points = np.column_stack([grid[~under_base], np.full(int((~under_base).sum()), -step_m / 2)])
    points.flags.writeable = False
    return points


def in_workspace(xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(..., 2) world xy, metres -> (...,) bool: inside the workspace square shrunk by ``margin`` metres."""
    xy = np.asarray(xy)
    (x0, x1), (y0, y1) = WORKSPACE_BOUNDS
    return (
        (xy[..., 0] >= x0 + margin)
        & (xy[..., 0] <= x1 - margin)
        & (xy[..., 1] >= y0 + margin)
        & (xy[..., 1] <= y1 - margin)
    )


def on_table(xyz: np.ndarray) -> np.ndarray:
    """(..., 3) world positions, metres -> (...,) bool: above the table top's footprint and not fallen."""
    xyz = np.asarray(xyz)
    dx = np.abs(xyz[..., 0] - TABLE_CENTER_XY[0]) <= TABLE_HALF_SIZE[0]
    dy = np.abs(xyz[..., 1] - TABLE_CENTER_XY[1]) <= TABLE_HALF_SIZE[1]
    return dx & dy & (xyz[..., 2] > -0.05)
