"""Which pushes are worth trying: a (16, 224, 224) bool mask over the policy's action space.

A push (direction k, ROI cell) is valid when
- the cup fits at its start: no cell under the cup's footprint (plus a clearance) is taller than
  ``free_height_m``, so the cup can descend to push height without landing on (or in) an object;
- the arm reaches both its start and its end with a vertical cup, at push height and at the pre-push
  and lift heights above them (``aer.episode.reachability.push_reach_map``);
- its path passes within ``near_target_m`` of a cell of the target, so it can change what hides it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from aer import geometry
from aer.config import check
from aer.geometry import CELL_M, NUM_DIRECTIONS, ROI, RoiWindow
from aer.skills.push import PushConfig
from aer_tasks.agent import CUP_RADIUS_M


@dataclass(frozen=True)
class ActionMaskConfig:
    """Rules of the push action mask (see the module docstring)."""

    cup_radius_m: float = CUP_RADIUS_M
    """Radius of the cup's footprint, metres."""
    start_clearance_m: float = 0.005
    """Free margin required around the cup's footprint at the start, metres."""
    free_height_m: float = 0.01
    """Cells lower than this count as free table, metres."""
    near_target_m: float = 0.03
    """The push path must pass within this distance of a target cell, metres."""
    path_samples: int = 11
    """Points checked along the path (start and end included)."""
    reach_stride: int = 8
    """Cells between the reachability map's IK samples."""

    def __post_init__(self):
        check(self.cup_radius_m > 0 and self.start_clearance_m >= 0, "cup_radius_m", "cup radius must be > 0, clearance >= 0")
        check(self.free_height_m > 0, "free_height_m", "must be > 0")
        check(self.near_target_m >= 0, "near_target_m", "must be >= 0")
        check(self.path_samples >= 2, "path_samples", "must be at least 2")
        check(self.reach_stride >= 1, "reach_stride", "must be at least 1")


def push_action_mask(
    height: np.ndarray, target_mask: np.ndarray, window: RoiWindow, reach: np.ndarray, config: ActionMaskConfig, push: PushConfig
) -> np.ndarray:
    """(16, 224, 224) bool valid pushes starting in the ROI ``window``, for pushes of ``push``'s length.

    ``height``: (448, 448) float32 metres; ``target_mask``: (448, 448) bool; ``reach``: (448, 448) bool.
    """
    reach_cells = int(np.ceil(push.length_m / CELL_M)) + 1
    near = _pad(_near_target(target_mask, config), reach_cells)
    reach_padded = _pad(reach, reach_cells)
    r0, c0 = window.row0 + reach_cells, window.col0 + reach_cells

    def roi_view(padded: np.ndarray, offset: np.ndarray) -> np.ndarray:
        dr, dc = int(offset[0]), int(offset[1])
        return padded[r0 + dr : r0 + dr + ROI, c0 + dc : c0 + dc + ROI]

    zero = np.zeros(2, int)
    base = _cup_fits(height, window, config) & roi_view(reach_padded, zero)
    mask = np.zeros((NUM_DIRECTIONS, ROI, ROI), bool)
    for k, offsets in enumerate(_path_offsets(push.length_m, config.path_samples)):
        path_near = roi_view(near, offsets[0]).copy()
        for offset in offsets[1:]:
            path_near |= roi_view(near, offset)
        mask[k] = base & roi_view(reach_padded, offsets[-1]) & path_near
    return mask


def without_pushes_near(mask: np.ndarray, window: RoiWindow, refused: list[tuple[int | None, tuple[float, float]]], radius_m: float) -> np.ndarray:
    """A copy of the (16, 224, 224) ``mask`` without the pushes that start within ``radius_m`` of a refused
    push's start (``refused``: (direction, start xy in world metres) each): in that direction only when one
    is given, in every direction for None."""
    mask = mask.copy()
    rows, cols = np.ogrid[:ROI, :ROI]
    for direction, start_xy in refused:
        row, col = window.world_to_cell(np.array(start_xy))
        outside = (rows - row) ** 2 + (cols - col) ** 2 > (radius_m / CELL_M) ** 2
        if direction is None:
            mask &= outside
        else:
            mask[direction] &= outside
    return mask


@lru_cache(maxsize=4)
def _path_offsets(push_length_m: float, samples: int) -> np.ndarray:
    """(16, samples, 2) int grid offsets of the points checked along each direction's path, start to end."""
    fractions = np.linspace(0.0, 1.0, samples)[None, :, None]
    steps = geometry.direction_vector(np.arange(NUM_DIRECTIONS))[:, None, :] * (push_length_m / CELL_M)
    return np.round(fractions * steps).astype(int)


def _cup_fits(height: np.ndarray, window: RoiWindow, config: ActionMaskConfig) -> np.ndarray:
    """(224, 224) bool over the ROI: no cell within the cup's footprint (+ clearance) is taller than
    ``free_height_m`` (cells beyond the workspace count as free table)."""
    radius = (config.cup_radius_m + config.start_clearance_m) / CELL_M
    margin = int(np.ceil(radius)) + 1
    occupied = np.pad(height > config.free_height_m, margin, constant_values=False)
    r0, c0 = window.row0, window.col0
    crop = occupied[r0 : r0 + ROI + 2 * margin, c0 : c0 + ROI + 2 * margin]
    distance_cells = cv2.distanceTransform((~crop).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return distance_cells[margin:-margin, margin:-margin] > radius


def _near_target(target_mask: np.ndarray, config: ActionMaskConfig) -> np.ndarray:
    """(448, 448) bool: cells within ``near_target_m`` of a target cell."""
    if not target_mask.any():
        return np.zeros_like(target_mask, bool)
    distance_cells = cv2.distanceTransform((~target_mask).astype(np.uint8), cv2.DIST_L2, 5)
    return distance_cells * CELL_M <= config.near_target_m


def _pad(grid_map: np.ndarray, cells: int) -> np.ndarray:
    """Pad a (448, 448) bool map with False, so shifted windows past the border read 'invalid'."""
    return np.pad(grid_map, cells, constant_values=False)
