"""The task's top-down RGB-D camera: its pose and its pinhole model (intrinsics and extrinsics)."""

from __future__ import annotations

import numpy as np
from mani_skill.utils import sapien_utils
from mani_skill.utils.structs import Pose

from aer_tasks import layout
from aer_tasks.poses import sapien_pose_matrix
from aer_tasks.visibility import PinholeCamera

TOP_CAMERA = "top_camera"
"""The top camera's sensor name (``obs["sensor_data"][TOP_CAMERA]``)."""


def top_camera_pose() -> Pose:
    """The top camera's pose: at ``layout.CAMERA_EYE``, looking straight down (SAPIEN camera frame)."""
    eye = np.asarray(layout.CAMERA_EYE)
    return sapien_utils.look_at(eye, [eye[0], eye[1], 0.0], up=list(layout.CAMERA_UP))


def top_pinhole(width: int, height: int) -> PinholeCamera:
    """Top camera with square pixels; the 640x480 default has ``CAMERA_FOVY_RAD`` vertical fov."""
    f = (layout.CAMERA_HEIGHT / 2) / np.tan(layout.CAMERA_FOVY_RAD / 2) * (width / layout.CAMERA_WIDTH)
    pose = top_camera_pose().sp
    # SAPIEN camera frame (x forward, y left, z up) -> OpenCV (x right, y down, z forward)
    gl_to_cv = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    cam_to_world = sapien_pose_matrix(pose)
    world_to_cam = np.eye(4)
    world_to_cam[:3, :3] = gl_to_cv @ cam_to_world[:3, :3].T
    world_to_cam[:3, 3] = -world_to_cam[:3, :3] @ cam_to_world[:3, 3]
    return PinholeCamera(width, height, f, f, width / 2, height / 2, world_to_cam)
