"""Geometry, defined once: the heightmap grid, pixel <-> world, the ROI rule, push directions and the
flat action index. Every other module takes these from here.

Grid convention: cell (row, col) of the 448 x 448 workspace map covers
``x in [x_min + row * CELL, x_min + (row + 1) * CELL)`` and ``y in [y_min + col * CELL, ...)``: rows run
along world +x (away from the robot), columns along world +y. Push direction ``k`` points at angle
``k * 22.5 deg`` from +x towards +y, so in grid units it moves ``(d_row, d_col) = (cos, sin)``.

Action index (policy and TorchRL env): ``a = k * ROI * ROI + row * ROI + col`` over the ROI crop, with
``k`` in [0, 16), ``row, col`` in [0, 224).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from aer_tasks.layout import WORKSPACE_BOUNDS, WORKSPACE_SIZE_M

CELL_M = 0.002
"""Heightmap cell side, metres."""
GRID = int(round(WORKSPACE_SIZE_M / CELL_M))
"""Cells per side of the workspace heightmap (448)."""
ROI = 224
"""Cells per side of the region of interest fed to the policy."""
ROI_HALF = ROI // 2
NUM_DIRECTIONS = 16
"""Push directions, 22.5 deg apart."""
X_MIN, Y_MIN = float(WORKSPACE_BOUNDS[0, 0]), float(WORKSPACE_BOUNDS[1, 0])
"""World coordinates of the grid's corner (row 0, col 0), metres."""

assert GRID == 448, GRID


def world_to_cell(xy: np.ndarray) -> np.ndarray:
    """(..., 2) world xy, metres -> (..., 2) int (row, col) of the workspace cell holding it (may be out of range)."""
    xy = np.asarray(xy, dtype=np.float64)
    return np.floor((xy - (X_MIN, Y_MIN)) / CELL_M).astype(np.int64)


def cell_to_world(cell: np.ndarray) -> np.ndarray:
    """(..., 2) (row, col), int or fractional -> (..., 2) world xy of the cell centre, metres."""
    return (np.asarray(cell, dtype=np.float64) + 0.5) * CELL_M + (X_MIN, Y_MIN)


def direction_angle(k: np.ndarray | int) -> np.ndarray:
    """Direction index (any int, wrapped mod 16) -> angle from +x towards +y, radians."""
    return (np.asarray(k) % NUM_DIRECTIONS) * (2 * np.pi / NUM_DIRECTIONS)


def direction_vector(k: np.ndarray | int) -> np.ndarray:
    """Direction index -> (..., 2) unit vector (dx, dy) in the world, equal to (d_row, d_col) in the grid."""
    angle = direction_angle(k)
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def angle_to_direction(angle: float) -> int:
    """Angle from +x towards +y, radians -> the nearest direction index in [0, 16)."""
    return int(np.round(angle / (2 * np.pi / NUM_DIRECTIONS))) % NUM_DIRECTIONS


@dataclass(frozen=True)
class RoiWindow:
    """The ROI crop: rows ``[row0, row0 + 224)`` and cols ``[col0, col0 + 224)`` of the workspace grid."""

    row0: int
    col0: int

    def crop(self, grid_map: np.ndarray) -> np.ndarray:
        """(448, 448, ...) workspace map -> (224, 224, ...) ROI crop (a view)."""
        return grid_map[self.row0 : self.row0 + ROI, self.col0 : self.col0 + ROI]

    def to_grid(self, roi_cell: np.ndarray) -> np.ndarray:
        """(..., 2) ROI (row, col) -> (..., 2) workspace-grid (row, col)."""
        return np.asarray(roi_cell) + (self.row0, self.col0)

    def to_roi(self, grid_cell: np.ndarray) -> np.ndarray:
        """(..., 2) workspace-grid (row, col) -> (..., 2) ROI (row, col) (may fall outside the crop)."""
        return np.asarray(grid_cell) - (self.row0, self.col0)

    def cell_to_world(self, roi_cell: np.ndarray) -> np.ndarray:
        """(..., 2) ROI (row, col) -> (..., 2) world xy of the cell centre, metres."""
        return cell_to_world(self.to_grid(roi_cell))

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world xy, metres -> (..., 2) int ROI (row, col)."""
        return self.to_roi(world_to_cell(xy))


def roi_window(target_mask: np.ndarray) -> RoiWindow | None:
    """The paper's ROI rule on a (448, 448) bool target mask; None when no target cell is seen.

    The window starts at the mask's centroid minus 112 cells along each axis, spans 224 cells, and is
    shifted back inside the map where it would cross a border.
    """
    moments = cv2.moments(target_mask.view(np.uint8), binaryImage=True)
    if moments["m00"] == 0:
        return None
    # image moments: x is the column, y the row
    start = np.round(np.array([moments["m01"], moments["m10"]]) / moments["m00"]).astype(int) - ROI_HALF
    row0, col0 = np.clip(start, 0, GRID - ROI)
    return RoiWindow(int(row0), int(col0))


def encode_action(direction: np.ndarray | int, row: np.ndarray | int, col: np.ndarray | int) -> np.ndarray:
    """(direction, ROI row, ROI col) -> flat action index in [0, 16 * 224 * 224)."""
    return (np.asarray(direction) * ROI + np.asarray(row)) * ROI + np.asarray(col)


def decode_action(action: np.ndarray | int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat action index -> (direction, ROI row, ROI col)."""
    action = np.asarray(action)
    if np.any((action < 0) | (action >= NUM_DIRECTIONS * ROI * ROI)):
        raise ValueError(f"action index out of range [0, {NUM_DIRECTIONS * ROI * ROI}): {action}")
    direction, rest = np.divmod(action, ROI * ROI)
    row, col = np.divmod(rest, ROI)
    return direction, row, col
