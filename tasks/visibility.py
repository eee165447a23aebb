"""Target visibility: visible target pixels in the top-down view / target pixels when seen alone.

Both counts come from one small SAPIEN camera that shares the top camera's pose and focal length, with
its principal point shifted so its pixel grid is exactly a window of the top camera's image around the
target (counts equal a full-resolution render, at a fraction of the cost). "Alone" hides every other
body's render component for one picture and restores it: physics is never touched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien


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
    """A small camera over the target's region of the top camera's image (see module docstring)."""

    def __init__(self, sub_scene: sapien.Scene, top: PinholeCamera, cam_pose: sapien.Pose, size: int = 256):
        """``cam_pose``: the top camera's SAPIEN pose (x forward, z up); ``size``: tile side, pixels."""
        self.top, self.size = top, size
        # ManiSkill's "minimal" shader: one int16 texture with position (mm) and the per-scene actor id.
        sapien.render.set_camera_shader_dir("minimal")
        sapien.render.set_picture_format("PositionSegmentation", "r16g16b16a16sint")
        self._entity = sapien.Entity()
        self._entity.name = "visibility_camera"
        self._camera = sapien.render.RenderCameraComponent(size, size)
        self._entity.add_component(self._camera)
        self._entity.set_pose(cam_pose)
        sub_scene.add_entity(self._entity)

    def measure(self, target: sapien.Entity, target_corners: np.ndarray, others: list[sapien.Entity]) -> VisibilityReading:
        """Count the target's pixels with and without ``others``; ``target_corners``: (8, 3) world bbox.

        The caller must have synced render poses (``scene.update_render()``).
        """
        window = self._window(target_corners)
        if window is None:
            return VisibilityReading(0.0, 0, 0)
        target_id = target.per_scene_id
        visible = self._count(target_id, window)
        hidden = [(body, body.visibility) for e in others for body in _render_bodies(e)]
        for body, _ in hidden:
            body.visibility = 0.0
        try:
            alone = self._count(target_id, window)
        finally:
            for body, shown in hidden:
                body.visibility = shown
        return VisibilityReading(visible / alone if alone else 0.0, visible, alone)

    def _window(self, corners: np.ndarray) -> tuple[int, int, int, int] | None:
        """Integer pixel window (u0, v0, u1, v1) of the top image covering the projected corners."""
        uv = self.top.project(corners)
        u0, v0 = np.floor(uv.min(0)).astype(int) - 2
        u1, v1 = np.ceil(uv.max(0)).astype(int) + 2
        u0, v0 = max(u0, 0), max(v0, 0)
        u1, v1 = min(u1, self.top.width), min(v1, self.top.height)
        return None if u1 <= u0 or v1 <= v0 else (u0, v0, u1, v1)

    def _count(self, target_id: int, window: tuple[int, int, int, int]) -> int:
        """Target pixels inside ``window``, rendered in ``size`` x ``size`` tiles of the top camera's grid."""
        u0, v0, u1, v1 = window
        total = 0
        for tv in range(v0, v1, self.size):
            for tu in range(u0, u1, self.size):
                self._camera.set_perspective_parameters(
                    0.01, 10.0, self.top.fx, self.top.fy, self.top.cx - tu, self.top.cy - tv, 0.0
                )
                self._camera.take_picture()
                seg = self._camera.get_picture("PositionSegmentation")[..., 3]
                tile = seg[: min(self.size, v1 - tv), : min(self.size, u1 - tu)]
                total += int(np.count_nonzero(tile == target_id))
        return total


def _render_bodies(entity: sapien.Entity) -> list:
    return [c for c in entity.components if isinstance(c, sapien.render.RenderBodyComponent)]
