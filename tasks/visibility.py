"""Target visibility: visible target pixels in the top-down view / target pixels when seen alone.

Both counts come from a segmentation-only SAPIEN camera (ManiSkill's "minimal" shader) with the top
camera's pose, intrinsics and pixel grid, counted inside the target's projected bounding box. "Alone" hides
every other body's render component for one picture and restores it: physics is never touched. On
lavapipe a 640 x 480 picture costs about 2.6x a 256 x 256 one: one target is measured with pictures of its
window only, many (the target draw at reset) with a few pictures of the whole view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien

FULL_VIEW_TILES = 3.0
"""A whole-view segmentation picture (640 x 480) costs about this many 256 x 256 tile pictures on lavapipe
(measured on this machine: ~200 vs ~65 ms)."""


@dataclass(frozen=True)
class PinholeCamera:
    """A pinhole camera in the OpenCV convention (x right, y down, z forward; pixel centres at +0.5)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    world_to_cam: np.ndarray
    """(4, 4) float64 extrinsic, world -> OpenCV camera frame, metres."""

    @property
    def intrinsic(self) -> np.ndarray:
        """(3, 3) float64 K matrix, pixels."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) world points, metres -> (N, 2) pixel coordinates (u, v), continuous."""
        cam = points @ self.world_to_cam[:3, :3].T + self.world_to_cam[:3, 3]
        return np.stack([self.fx * cam[:, 0] / cam[:, 2] + self.cx, self.fy * cam[:, 1] / cam[:, 2] + self.cy], 1)


@dataclass(frozen=True)
class VisibilityReading:
    """One visibility measurement of the target."""

    visibility: float
    """visible_pixels / alone_pixels in [0, 1]; 0 when the target is out of view."""
    visible_pixels: int
    """Target pixels in the top-down view with everything present."""
    alone_pixels: int
    """Target pixels with every other body hidden from the render."""


class VisibilityCamera:
    """Segmentation-only cameras on the top camera's pixel grid (see module docstring)."""

    def __init__(self, sub_scene: sapien.Scene, top: PinholeCamera, cam_pose: sapien.Pose, tile: int = 256):
        """``cam_pose``: the top camera's SAPIEN pose (x forward, z up); ``tile``: side of the window camera, pixels."""
        self.top, self.tile = top, tile
        # ManiSkill's "minimal" shader: one int16 texture with position (mm) and the per-scene actor id.
        sapien.render.set_camera_shader_dir("minimal")
        sapien.render.set_picture_format("PositionSegmentation", "r16g16b16a16sint")
        self._entity = sapien.Entity()
        self._entity.name = "visibility_camera"
        self._tile_camera = sapien.render.RenderCameraComponent(tile, tile)
        self._view_camera = sapien.render.RenderCameraComponent(top.width, top.height)
        self._view_camera.set_perspective_parameters(0.01, 10.0, top.fx, top.fy, top.cx, top.cy, 0.0)
        self._entity.add_component(self._tile_camera)
        self._entity.add_component(self._view_camera)
        self._entity.set_pose(cam_pose)
        sub_scene.add_entity(self._entity)

    def measure(self, targets: list[sapien.Entity], corners: list[np.ndarray], hideable: list[sapien.Entity]) -> list[VisibilityReading]:
        """Visibility of each of ``targets`` (with ``corners``: its (8, 3) world bounding box); ``hideable``:
        every body that may hide a target (the other objects, the robot), shown again afterwards.

        One target: pictures of its window only, in ``tile`` x ``tile`` pieces (cheapest). Several: one
        picture of the whole view gives every visible count; for the alone counts (:meth:`_alone_counts`),
        targets whose windows do not overlap share a picture (no pixel of one can fall in the other's
        window; or tiles of each window, when fewer pictures), and a target with no
        visible pixel needs none (its visibility is 0 either way). The caller must have synced render
        poses (``scene.update_render()``).
        """
        windows = [self._window(c) for c in corners]
        if len(targets) == 1:
            region = windows[0]
            if region is None:
                return [VisibilityReading(0.0, 0, 0)]
        else:
            region = (0, 0, self.top.width, self.top.height)
        seg = self._segmentation(region)
        visible = [_count(seg, region, t.per_scene_id, w) if w else 0 for t, w in zip(targets, windows)]
        alone = self._alone_counts([i for i, v in enumerate(visible) if v > 0], targets, windows, hideable)
        return [VisibilityReading(v / alone[i] if alone.get(i) else 0.0, v, alone.get(i, 0)) for i, v in enumerate(visible)]

    def measure_from(
        self, segmentation: np.ndarray, targets: list[sapien.Entity], corners: list[np.ndarray], hideable: list[sapien.Entity],
        known_alone: list[int | None],
    ) -> list[VisibilityReading]:
        """As :meth:`measure`, with the visible counts read from ``segmentation``, an (H, W) per-scene-id
        picture of the whole top view (the RGB-D camera's segmentation equals this camera's, pixel for
        pixel on the CPUs measured; an edge pixel may differ on another), and the alone counts of ``known_alone`` reused where not None (a target whose pose has
        not changed since they were counted): only the other visible targets need pictures."""
        windows = [self._window(c) for c in corners]
        full = (0, 0, self.top.width, self.top.height)
        visible = [_count(segmentation, full, t.per_scene_id, w) if w else 0 for t, w in zip(targets, windows)]
        alone = self._alone_counts([i for i, v in enumerate(visible) if v > 0 and known_alone[i] is None], targets, windows, hideable)
        alone.update({i: a for i, a in enumerate(known_alone) if a is not None and visible[i] > 0})
        return [VisibilityReading(v / alone[i] if alone.get(i) else 0.0, v, alone.get(i, 0)) for i, v in enumerate(visible)]

    def _alone_counts(self, indices: list[int], targets: list, windows: list, hideable: list) -> dict[int, int]:
        """Pixels of ``targets[i]`` (i in ``indices``) with every other body of ``hideable`` hidden, the
        cheaper of two ways (the counts are the same): each target over its own window in tiles, or
        whole-view pictures shared by targets whose windows do not overlap (one costs about
        ``FULL_VIEW_TILES`` tiles)."""
        full = (0, 0, self.top.width, self.top.height)
        groups = _disjoint_groups(indices, windows)
        tiles = sum(self._tiles(windows[i]) for i in indices)
        tiled = tiles <= FULL_VIEW_TILES * len(groups)
        counts = {}
        for group in [[i] for i in indices] if tiled else groups:
            region = windows[group[0]] if tiled else full
            shown = {id(targets[i]) for i in group}
            seg = self._segmentation(region, hidden=[e for e in hideable if id(e) not in shown])
            for i in group:
                counts[i] = _count(seg, region, targets[i].per_scene_id, windows[i])
        return counts

    def _tiles(self, window: tuple[int, int, int, int]) -> int:
        """Tile pictures that cover ``window``."""
        u0, v0, u1, v1 = window
        return -(-(u1 - u0) // self.tile) * -(-(v1 - v0) // self.tile)

    def _window(self, corners: np.ndarray) -> tuple[int, int, int, int] | None:
        """Integer pixel window (u0, v0, u1, v1) of the top image covering the projected corners."""
        uv = self.top.project(corners)
        u0, v0 = np.floor(uv.min(0)).astype(int) - 2
        u1, v1 = np.ceil(uv.max(0)).astype(int) + 2
        u0, v0 = max(u0, 0), max(v0, 0)
        u1, v1 = min(u1, self.top.width), min(v1, self.top.height)
        return None if u1 <= u0 or v1 <= v0 else (u0, v0, u1, v1)

    def _segmentation(self, region: tuple[int, int, int, int], hidden: list[sapien.Entity] = ()) -> np.ndarray:
        """(v1 - v0, u1 - u0) int16 per-scene actor ids over ``region`` (u0, v0, u1, v1) of the top image,
        with the render bodies of ``hidden`` off: the whole-view camera for the whole view, else tiles."""
        bodies = [(body, body.visibility) for e in hidden for body in _render_bodies(e)]
        for body, _ in bodies:
            body.visibility = 0.0
        try:
            if region == (0, 0, self.top.width, self.top.height):
                self._view_camera.take_picture()
                return self._view_camera.get_picture("PositionSegmentation")[..., 3]
            return self._tiled(region)
        finally:
            for body, shown in bodies:
                body.visibility = shown

    def _tiled(self, region: tuple[int, int, int, int]) -> np.ndarray:
        u0, v0, u1, v1 = region
        out = np.empty((v1 - v0, u1 - u0), np.int16)
        for tv in range(v0, v1, self.tile):
            for tu in range(u0, u1, self.tile):
                self._tile_camera.set_perspective_parameters(0.01, 10.0, self.top.fx, self.top.fy, self.top.cx - tu, self.top.cy - tv, 0.0)
                self._tile_camera.take_picture()
                h, w = min(self.tile, v1 - tv), min(self.tile, u1 - tu)
                out[tv - v0 : tv - v0 + h, tu - u0 : tu - u0 + w] = self._tile_camera.get_picture("PositionSegmentation")[:h, :w, 3]
        return out


def _count(seg: np.ndarray, region: tuple[int, int, int, int], actor_id: int, window: tuple[int, int, int, int]) -> int:
    """Pixels of ``actor_id`` inside ``window`` of a segmentation picture over ``region`` (both (u0, v0, u1, v1))."""
    u0, v0, u1, v1 = window
    return int(np.count_nonzero(seg[v0 - region[1] : v1 - region[1], u0 - region[0] : u1 - region[0]] == actor_id))


def _disjoint_groups(indices: list[int], windows: list) -> list[list[int]]:
    """``indices`` split greedily into groups whose pixel windows do not overlap."""
    groups: list[list[int]] = []
    for i in indices:
        for group in groups:
            if all(_apart(windows[i], windows[j]) for j in group):
                group.append(i)
                break
        else:
            groups.append([i])
    return groups


def _apart(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]


def _render_bodies(entity: sapien.Entity) -> list:
    return [c for c in entity.components if isinstance(c, sapien.render.RenderBodyComponent)]
