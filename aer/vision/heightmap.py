"""From one RGB-D + segmentation frame to the workspace heightmaps.

depth + intrinsics/extrinsics -> world point cloud -> per-cell top-most point -> height (metres above the
table, max z per cell, empty cells 0), colour, object id and target mask over the 448 x 448 grid of
``aer.geometry``. Vectorised with one torch ``scatter_reduce(amax)``: no Python loop over points.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import torch

from aer.geometry import CELL_M, GRID, X_MIN, Y_MIN

DEPTH_BIAS_M = 0.0005
"""ManiSkill's depth is whole millimetres, truncated: adding half a millimetre removes the bias."""
_Z_QUANT_M = 1.0e-4
"""Height quantum of the sort key that picks each cell's top-most point (0.1 mm)."""
_INDEX_BITS = 20
"""Bits of the sort key holding the point index (up to ~1 M pixels per frame)."""


@dataclass(frozen=True)
class CameraFrame:
    """One top-camera frame, as ManiSkill's observation holds it (batch dimension removed)."""

    depth_m: np.ndarray
    """(H, W) float32 depth along the optical axis, metres; 0 where nothing was hit."""
    rgb: np.ndarray
    """(H, W, 3) uint8 colour."""
    segmentation: np.ndarray
    """(H, W) int32 per-scene actor id."""
    intrinsic: np.ndarray
    """(3, 3) float64 K, pixels (OpenCV convention)."""
    world_to_cam: np.ndarray
    """(4, 4) or (3, 4) float64 extrinsic, world -> OpenCV camera, metres."""

    @classmethod
    def capture(cls, task, camera: str = "top_camera") -> CameraFrame:
        """A new frame of ``task`` (the ManiSkill env, unwrapped) as it is now: its observation without the
        info (``task.evaluate()`` would render the visibility pictures besides)."""
        return cls.from_observation(task.get_obs(info={}), camera)

    @classmethod
    def from_observation(cls, obs: dict, camera: str = "top_camera") -> CameraFrame:
        """Read a ManiSkill observation (``obs_mode`` with rgb, depth and segmentation) of one env."""
        data, param = obs["sensor_data"][camera], obs["sensor_param"][camera]
        depth_mm = data["depth"][0, ..., 0].numpy().astype(np.float32)
        depth_m = np.where(depth_mm > 0, depth_mm * 1e-3 + DEPTH_BIAS_M, 0.0).astype(np.float32)
        return cls(
            depth_m=depth_m,
            rgb=data["rgb"][0].numpy(),
            segmentation=data["segmentation"][0, ..., 0].numpy().astype(np.int32),
            intrinsic=param["intrinsic_cv"][0].numpy().astype(np.float64),
            world_to_cam=param["extrinsic_cv"][0].numpy().astype(np.float64),
        )


@dataclass(frozen=True)
class HeightMaps:
    """Maps over the 448 x 448 workspace grid (``aer.geometry``), from each cell's top-most point."""

    height: np.ndarray
    """(448, 448) float32 metres above the table; 0 for the table and for cells no point fell in."""
    top_pixel: np.ndarray
    """(448, 448) int64 flat index (v * W + u) of the camera pixel seen at the cell's top; -1 where empty."""
    frame: CameraFrame
    """The frame the maps were made from."""

    @property
    def observed(self) -> np.ndarray:
        """(448, 448) bool: at least one point fell in the cell (False in occlusion shadows)."""
        return self.top_pixel >= 0

    @property
    def object_id(self) -> np.ndarray:
        """(448, 448) int32 per-scene actor id of the top-most point; -1 where empty."""
        return np.where(self.observed, self.frame.segmentation.reshape(-1)[self.top_pixel], -1)

    @property
    def color(self) -> np.ndarray:
        """(448, 448, 3) uint8 colour of the top-most point; 0 where empty."""
        return self.frame.rgb.reshape(-1, 3)[self.top_pixel] * self.observed[..., None]

    def mask_of(self, actor_id: int) -> np.ndarray:
        """(448, 448) bool: cells whose top-most point belongs to ``actor_id`` (e.g. the target)."""
        return (self.frame.segmentation.reshape(-1)[self.top_pixel] == actor_id) & self.observed


def boundaries(ids: np.ndarray) -> np.ndarray:
    """(H, W) bool: the cells of an (H, W) id map (e.g. each cell's top-most object, -1 for none) whose id
    differs from a 4-neighbour's: the outline of every object in the top view, on both sides of it."""
    out = np.zeros(ids.shape, bool)
    vertical, horizontal = ids[1:] != ids[:-1], ids[:, 1:] != ids[:, :-1]
    out[1:] |= vertical
    out[:-1] |= vertical
    out[:, 1:] |= horizontal
    out[:, :-1] |= horizontal
    return out


def footprint(points_xy: np.ndarray) -> np.ndarray:
    """(GRID, GRID) bool: the workspace cells inside the convex hull of (V, 2) world xy points, metres (an
    object's top-view footprint from its mesh's vertices; convex, so a concave object's is its hull's)."""
    import cv2

    from aer.geometry import world_to_cell

    out = np.zeros((GRID, GRID), np.uint8)
    cells = world_to_cell(points_xy)[:, ::-1].astype(np.int32)  # (col, row): cv2's (x, y)
    cv2.fillConvexPoly(out, cv2.convexHull(cells), 1)
    return out.astype(bool)


def depth_to_world(depth_m: np.ndarray, intrinsic: np.ndarray, world_to_cam: np.ndarray) -> np.ndarray:
    """(H, W) depth, metres -> (H, W, 3) float32 world points, metres (pixel centres at +0.5)."""
    x, y, z = _world_xyz(torch.from_numpy(depth_m), intrinsic, world_to_cam)
    return torch.stack([x, y, z], -1).reshape(*depth_m.shape, 3).numpy()


def make_heightmaps(frame: CameraFrame) -> HeightMaps:
    """Project the frame's points into the workspace grid, keeping each cell's top-most point."""
    depth = torch.from_numpy(frame.depth_m)
    x, y, z = _world_xyz(depth, frame.intrinsic, frame.world_to_cam)
    depth = depth.reshape(-1)
    row = x.sub_(X_MIN).div_(CELL_M).floor_().to(torch.int32)
    col = y.sub_(Y_MIN).div_(CELL_M).floor_().to(torch.int32)
    valid = (depth > 0) & (row >= 0) & (row < GRID) & (col >= 0) & (col < GRID)
    # points outside the grid go to one extra slot past the end, so no compaction is needed
    flat = torch.where(valid, row * GRID + col, GRID * GRID).to(torch.int64)
    z = z.clamp_min_(0.0)
    # one key per point: height in the high bits, its pixel index in the low bits, so amax per cell
    # yields the top-most point itself (a defined winner, unlike duplicate-index assignment)
    key = (torch.round(z / _Z_QUANT_M).to(torch.int64) << _INDEX_BITS) | torch.arange(depth.numel())
    best = torch.full((GRID * GRID + 1,), -1, dtype=torch.int64)
    best.scatter_reduce_(0, flat, key, "amax", include_self=True)
    best = best[:-1]
    observed = best >= 0
    top_pixel = torch.where(observed, best & ((1 << _INDEX_BITS) - 1), -1)
    height = torch.where(observed, z[top_pixel.clamp_min(0)], 0.0)
    shape = (GRID, GRID)
    return HeightMaps(height.reshape(shape).numpy(), top_pixel.reshape(shape).numpy(), frame)


def obstacle_points(frame: CameraFrame, exclude_ids: list[int]) -> np.ndarray:
    """(N, 3) float32 world points of everything the camera sees except actors in ``exclude_ids`` (e.g. the
    robot's links), metres: the planner's obstacles."""
    keep = (frame.depth_m > 0) & ~np.isin(frame.segmentation, exclude_ids)
    return depth_to_world(frame.depth_m, frame.intrinsic, frame.world_to_cam)[keep]


def height_change(before: np.ndarray, after: np.ndarray, threshold_m: float = 0.01, region: np.ndarray | None = None) -> int:
    """Cells whose height changed by more than ``threshold_m`` (metres), within the bool ``region`` if given.

    ``before``/``after``: same-shape height maps (the ROI by default; pass a tighter mask around the target
    so far-away pushes don't count).
    """
    changed = np.abs(after - before) > threshold_m
    return int(np.count_nonzero(changed & region if region is not None else changed))


def _world_xyz(depth_m: torch.Tensor, intrinsic: np.ndarray, world_to_cam: np.ndarray) -> torch.Tensor:
    """(H, W) depth, metres -> three (H * W,) float32 world coordinates x, y, z, metres (contiguous, fresh)."""
    origin, rays = _camera_rays(tuple(depth_m.shape), _key(intrinsic), _key(world_to_cam))
    depth = depth_m.reshape(-1)
    return tuple(torch.addcmul(origin[i], depth, rays[i]) for i in range(3))


def _key(matrix: np.ndarray) -> bytes:
    return np.ascontiguousarray(matrix, dtype=np.float64).tobytes()


@lru_cache(maxsize=8)
def _camera_rays(shape: tuple[int, int], intrinsic_key: bytes, extrinsic_key: bytes) -> tuple[torch.Tensor, torch.Tensor]:
    """Camera centre (3,) and (3, H * W) world ray per pixel, scaled to unit optical depth (cached per camera)."""
    intrinsic = np.frombuffer(intrinsic_key).reshape(3, 3)
    extrinsic = np.frombuffer(extrinsic_key).reshape(-1, 4)[:3]
    h, w = shape
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    cam = np.stack([(u - intrinsic[0, 2]) / intrinsic[0, 0], (v - intrinsic[1, 2]) / intrinsic[1, 1], np.ones_like(u)], -1)
    rot, trans = extrinsic[:, :3], extrinsic[:, 3]
    rays = np.ascontiguousarray((cam.reshape(-1, 3) @ rot).T, dtype=np.float32)  # R^T applied to each ray
    origin = (-rot.T @ trans).astype(np.float32)
    return torch.from_numpy(origin), torch.from_numpy(rays)
