"""Motion planning for the suction Panda: the mplib planner over the agent's URDF + SRDF.

Frames: mplib works in the robot base frame; the base sits at ``aer_tasks.layout.ROBOT_BASE_XYZ`` facing
+x, so world and base frames differ by that translation only.
"""

from __future__ import annotations

import numpy as np
from transforms3d.quaternions import qmult

from aer_tasks.agent import PandaSuction, resolved_srdf_path, resolved_urdf_path
from aer_tasks.layout import ROBOT_BASE_XYZ

CUP_DOWN_WXYZ = np.array([0.0, 1.0, 0.0, 0.0])
"""Orientation of the TCP with the cup axis (+z of ``suction_tip``) pointing straight down."""


def make_planner():
    """An ``mplib.Planner`` for the suction Panda's arm, TCP ``suction_tip``."""
    import mplib

    return mplib.Planner(urdf=str(resolved_urdf_path()), srdf=str(resolved_srdf_path()), move_group=PandaSuction.tcp_link_name)


def world_to_base(position_world: np.ndarray) -> np.ndarray:
    """(..., 3) world position, metres -> robot base frame, metres."""
    return np.asarray(position_world, dtype=np.float64) - np.asarray(ROBOT_BASE_XYZ)


def cup_down_pose(position_world: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """[x, y, z, qw, qx, qy, qz] goal in the base frame: TCP at ``position_world``, cup down, turned by ``yaw``."""
    q_yaw = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    return np.concatenate([world_to_base(position_world), qmult(q_yaw, CUP_DOWN_WXYZ)])
