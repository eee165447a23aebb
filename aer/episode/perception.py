"""Everything the policy and the primitives know about the scene, from one camera frame.

``Perceiver.perceive(frame, target_id)`` -> :class:`Perception`: workspace heightmaps, the target's
mask, the ROI window and crops, the push action mask and whether any push is valid. Only the camera
(depth, colour, segmentation) and its parameters are used; simulator state enters only through the
``oracle`` option of the target pose estimate (``aer.vision.pose_estimation``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from aer.config import check
from aer.episode.action_mask import ActionMaskConfig, push_action_mask
from aer.episode.reachability import push_reach_map
from aer.geometry import CELL_M, RoiWindow, roi_window
from aer.skills.push import PushConfig
from aer.vision.heightmap import CameraFrame, HeightMaps, height_change, make_heightmaps


@dataclass(frozen=True)
class PerceptionConfig:
    """Perception settings."""

    action_mask: ActionMaskConfig = field(default_factory=ActionMaskConfig)
    """Which pushes are valid."""
    change_threshold_m: float = 0.01
    """A cell counts as changed when its height moved by more than this, metres."""
    change_region: Literal["roi", "target"] = "roi"
    """Where changes are counted: the whole ROI (the paper), or only near the target (far pushes earn nothing)."""
    target_neighbourhood_m: float = 0.05
    """With ``change_region: target``: cells within this distance of the target count, metres."""

    def __post_init__(self):
        check(self.change_threshold_m > 0, "change_threshold_m", "must be > 0")
        check(self.target_neighbourhood_m > 0, "target_neighbourhood_m", "must be > 0")


@dataclass(frozen=True)
class Perception:
    """One frame, perceived."""

    maps: HeightMaps
    """Workspace heightmaps (448 x 448)."""
    target_mask: np.ndarray
    """(448, 448) bool: cells whose top-most point is the target."""
    window: RoiWindow | None
    """The ROI, or None when no target cell is seen (the target is out of sight)."""
    action_mask: np.ndarray | None
    """(16, 224, 224) bool valid pushes in the ROI, or None without an ROI."""

    @property
    def target_seen(self) -> bool:
        return self.window is not None

    @property
    def any_valid_push(self) -> bool:
        """Whether at least one push is valid (when none, the episode must not pick one)."""
        return self.action_mask is not None and bool(self.action_mask.any())

    def roi(self, grid_map: np.ndarray) -> np.ndarray:
        """(224, 224, ...) crop of a (448, 448, ...) map at this frame's ROI."""
        if self.window is None:
            raise ValueError("no ROI: the target is not seen")
        return self.window.crop(grid_map)


class Perceiver:
    """Turns camera frames into :class:`Perception` (holds the reachability map, computed once)."""

    def __init__(self, config: PerceptionConfig = PerceptionConfig(), push: PushConfig | None = None):
        """``push``: the episode's push geometry (``EpisodeConfig.push``; None: its defaults)."""
        self.config, self.push = config, push or PushConfig()
        self.reach = push_reach_map(self.push, config.action_mask.reach_stride)
        """(448, 448) bool: a push may start or end at each cell (``aer.episode.reachability.push_reach_map``)."""

    def perceive(self, frame: CameraFrame, target_id: int) -> Perception:
        """Heightmaps, target mask, ROI and action mask of ``frame``; ``target_id``: the target's segmentation id."""
        maps = make_heightmaps(frame)
        target_mask = maps.mask_of(target_id)
        window = roi_window(target_mask)
        action_mask = None if window is None else self.action_mask(maps.height, target_mask, window)
        return Perception(maps, target_mask, window, action_mask)

    def action_mask(self, height: np.ndarray, target_mask: np.ndarray, window: RoiWindow) -> np.ndarray:
        """(16, 224, 224) bool valid pushes in ``window`` of the (448, 448) ``height`` (metres) and
        ``target_mask`` (bool), under this perceiver's reach map, mask rules and push geometry."""
        return push_action_mask(height, target_mask, window, self.reach, self.config.action_mask, self.push)

    def height_change(self, before: Perception, after: Perception) -> int:
        """Cells changed by more than the threshold between two frames, in ``before``'s ROI or near its target."""
        return self.height_change_around(before.maps, before.target_mask, before.window, after.maps)

    def height_change_around(self, before: HeightMaps, target_mask: np.ndarray, window: RoiWindow | None, after: HeightMaps) -> int:
        """As :meth:`height_change` for any object: ``target_mask`` (448, 448) bool and its ROI ``window``
        in the ``before`` maps (0 when ``window`` is None: the object is out of sight)."""
        if window is None:
            return 0
        if self.config.change_region == "roi":
            return height_change(window.crop(before.height), window.crop(after.height), self.config.change_threshold_m)
        radius = int(np.ceil(self.config.target_neighbourhood_m / CELL_M))
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        region = cv2.dilate(target_mask.astype(np.uint8), disk) > 0
        return height_change(before.height, after.height, self.config.change_threshold_m, region)
