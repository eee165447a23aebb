"""The clutter task's configuration (``gym.make("AERClutter-v1", config=ClutterConfig(...))``, or its
fields as keyword arguments): scene, camera, goal, success and suction settings, each range-checked."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aer_tasks import layout
from aer_tasks.agent import SuctionConfig
from aer_tasks.config_checks import check
from aer_tasks.objects import CATALOGUE, DEFAULT_MODEL_IDS, NON_TARGET_MODEL_IDS, AssetSet


@dataclass(frozen=True)
class ClutterConfig:
    """Scene, camera, goal and success settings of the clutter task (``gym.make`` keyword arguments)."""

    num_objects: int = 12
    """Objects in the pile, drawn with replacement from ``model_ids``."""
    model_ids: tuple[str, ...] = DEFAULT_MODEL_IDS
    """Classes to draw from (YCB model ids of the catalogue)."""
    asset_set: AssetSet = "ycb"
    """'ycb': the YCB meshes found by the asset check; 'proxy': boxes/cylinders of the same size (no files)."""
    pile_half_size: float = 0.12
    """Drop positions are uniform over a square of this half side around the pile centre, metres."""
    drop_clearance: float = 0.03
    """Gap between the falling object's bounding sphere and the pile top at release, metres."""
    max_redrops: int = 5
    """Times an object that ends outside the workspace is dropped again before the scene is resampled."""
    settle_max_steps: int = 600
    """Physics steps allowed for the pile to come to rest after one drop (100 Hz)."""
    target_visibility_range: tuple[float, float] = (0.01, 1.0)
    """The target is drawn uniformly among objects whose visibility lies in [low, high]; e.g. (0.01, 0.2)
    for challenging scenes. A pile with no such object is dropped again (up to ``max_scene_attempts``).
    The default low of 1 % keeps targets the camera cannot see at all (no mask, so no ROI to search)."""
    max_scene_attempts: int = 20
    """Piles tried per reset before giving up on ``target_visibility_range``."""
    goal_xy: tuple[float, float] = layout.GOAL_PAD_XY
    """Goal spot on the table, metres (outside the workspace, so the pile never covers it)."""
    goal_yaw: float | None = 0.0
    """Goal rotation about the vertical from the canonical upright pose, radians; None draws it uniformly."""
    success_distance: float = 0.02
    """Success: target position within this distance of the goal pose, metres."""
    success_angle_deg: float = 15.0
    """Success: target orientation within this angle of the goal pose (modulo yaw symmetry), degrees."""
    camera_width: int = layout.CAMERA_WIDTH
    """Top camera width, pixels (the view's extent is kept: the focal length scales with the width)."""
    camera_height: int = layout.CAMERA_HEIGHT
    """Top camera height, pixels."""
    visibility_tile: int = 256
    """Side of the visibility camera's window tiles, pixels."""
    suction: SuctionConfig = field(default_factory=SuctionConfig)
    """Suction realism (seal angle, finite hold force, slip); ``SuctionConfig(ideal=True)``: a rigid weld."""

    def __post_init__(self):
        check(self.num_objects >= 1, "num_objects", f"must be at least 1, got {self.num_objects}")
        check(len(self.model_ids) > 0, "model_ids", "must name at least one class")
        for m in self.model_ids:
            check(m in CATALOGUE, "model_ids", f"holds unknown model id '{m}' (known: {', '.join(CATALOGUE)})")
        check(
            any(m not in NON_TARGET_MODEL_IDS for m in self.model_ids),
            "model_ids",
            "must hold at least one class that can be a target (not only wood blocks)",
        )
        check(0.0 < self.pile_half_size <= layout.WORKSPACE_SIZE_M / 2, "pile_half_size", "must be in (0, 0.448] m")
        cx, cy = layout.PILE_CENTER_XY
        farthest = float(np.hypot(cx + self.pile_half_size, abs(cy) + self.pile_half_size))
        check(
            farthest <= layout.CUP_DOWN_REACH_M, "pile_half_size",
            f"{self.pile_half_size} m drops objects up to {farthest:.2f} m from the robot base, beyond the "
            f"{layout.CUP_DOWN_REACH_M} m a vertical cup reaches: use at most {_max_pile_half_size():.3f} m",
        )
        low, high = self.target_visibility_range
        check(0.0 <= low <= high <= 1.0, "target_visibility_range", f"must satisfy 0 <= low <= high <= 1, got {low, high}")
        check(self.max_scene_attempts >= 1, "max_scene_attempts", "must be at least 1")
        check(self.success_distance > 0 and self.success_angle_deg > 0, "success_distance", "tolerances must be > 0")
        check(self.camera_width >= 32 and self.camera_height >= 32, "camera_width", "camera must be at least 32 x 32")


def _max_pile_half_size() -> float:
    """The largest drop square (half side, metres) whose far corners a vertical cup still reaches."""
    cx, cy = layout.PILE_CENTER_XY
    # (cx + h)^2 + (|cy| + h)^2 = R^2, solved for h >= 0
    b, c = cx + abs(cy), cx * cx + cy * cy - layout.CUP_DOWN_REACH_M**2
    return float((-b + np.sqrt(b * b - 2 * c)) / 2)
