"""Pose conversions, defined once: every module that turns one representation of a pose or rotation into
another calls this one (``aer_tasks`` sits below ``aer``, so both can).

Conventions: quaternions are (4,) ``[qw, qx, qy, qz]`` (scalar first, as SAPIEN and ManiSkill give them);
rotations (3, 3); poses (4, 4) homogeneous matrices mapping a body frame to the world, metres; 7-vectors
``[x, y, z, qw, qx, qy, qz]`` (the motion planner's goals).

Some conversions exist in two numerical forms, e.g. a quaternion's matrix by the closed form of
:func:`pose_matrix` and by :func:`quat_to_rotation` (SciPy). They agree to about 1e-16 but not bit for bit, and
an episode's outcome depends on the last bit (contacts, IK restarts): each caller keeps the form its results
were recorded with, and each function's docstring says whose formula it is.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

_FLOAT_EPS = np.finfo(np.float64).eps


# ---------------------------------------------------------------- (4, 4) poses and 7-vectors
def pose_matrix(position: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(3,) metres and (4,) wxyz quaternion (normalised here) -> (4, 4) float64 pose (closed form)."""
    w, x, y, z = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)
    matrix = np.eye(4)
    matrix[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    matrix[:3, 3] = position
    return matrix


def sim_pose_matrix(pose) -> np.ndarray:
    """(4, 4) float64 pose of the first (only) env of a ManiSkill batched ``Pose`` (an actor's or a link's)."""
    return pose_matrix(pose.p[0].numpy(), pose.q[0].numpy())


def sapien_pose_matrix(pose) -> np.ndarray:
    """(4, 4) float32 pose of a ``sapien.Pose`` (SAPIEN's own conversion)."""
    return pose.to_transformation_matrix()


def pose_from_rotation(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(3,) metres and (3, 3) rotation -> (4, 4) float64 pose."""
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation, position
    return pose


def pose7(matrix: np.ndarray) -> np.ndarray:
    """(4, 4) pose -> (7,) ``[x, y, z, qw, qx, qy, qz]`` (quaternion by :func:`rotation_to_quat`)."""
    return np.concatenate([matrix[:3, 3], rotation_to_quat(matrix[:3, :3])])


# ---------------------------------------------------------------- quaternions <-> rotations (SciPy)
def rotation_to_quat(rotation: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> (4,) wxyz quaternion (SciPy's ``from_matrix``; either sign)."""
    return Rotation.from_matrix(rotation).as_quat(scalar_first=True)


def quat_to_rotation(quat: np.ndarray) -> np.ndarray:
    """(4,) wxyz quaternion (normalised here) -> (3, 3) float64 rotation (SciPy's ``as_matrix``)."""
    return Rotation.from_quat(quat, scalar_first=True).as_matrix()


def rotvec_to_rotation(rotvec: np.ndarray) -> np.ndarray:
    """(3,) rotation vector (axis times angle, radians) -> (3, 3) rotation (SciPy)."""
    return Rotation.from_rotvec(rotvec).as_matrix()


def yaw_rotation(yaw: float) -> np.ndarray:
    """(3, 3) rotation by ``yaw`` radians about world z (SciPy's ``from_euler('z')``)."""
    return Rotation.from_euler("z", yaw).as_matrix()


def quat_yaw(quat: np.ndarray) -> float:
    """The yaw, radians, of a (4,) wxyz quaternion: the last of its extrinsic x-y-z Euler angles (SciPy)."""
    return Rotation.from_quat(quat, scalar_first=True).as_euler("xyz")[2]


def rotation_aligning(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(3, 3) smallest rotation turning the (3,) direction ``source`` onto ``target`` (SciPy's ``align_vectors``)."""
    rotation, _ = Rotation.align_vectors([target], [source])
    return rotation.as_matrix()


# ---------------------------------------------------------------- closed forms (transforms3d's formulas)
def sim_quat_to_rotation(quat: np.ndarray) -> np.ndarray:
    """(4,) wxyz quaternion, any norm -> (3, 3) rotation in the quaternion's own precision (float32 for the
    simulator's poses): transforms3d's ``quat2mat``, used by the task's goal error and visibility boxes."""
    w, x, y, z = quat
    norm2 = w * w + x * x + y * y + z * z
    if norm2 < _FLOAT_EPS:
        return np.eye(3)
    s = 2.0 / norm2
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    return np.array(
        [
            [1.0 - (yy + zz), xy - wz, xz + wy],
            [xy + wz, 1.0 - (xx + zz), yz - wx],
            [xz - wy, yz + wx, 1.0 - (xx + yy)],
        ]
    )


def nearest_quat(rotation: np.ndarray) -> np.ndarray:
    """(3, 3) rotation, possibly not quite orthonormal -> (4,) wxyz unit quaternion with qw >= 0: the
    eigenvector method of Bar-Itzhack (transforms3d's ``mat2quat``)."""
    qxx, qyx, qzx, qxy, qyy, qzy, qxz, qyz, qzz = rotation.flat
    k = np.array(
        [
            [qxx - qyy - qzz, 0, 0, 0],
            [qyx + qxy, qyy - qxx - qzz, 0, 0],
            [qzx + qxz, qzy + qyz, qzz - qxx - qyy, 0],
            [qyz - qzy, qzx - qxz, qxy - qyx, qxx + qyy + qzz],
        ]
    ) / 3.0
    values, vectors = np.linalg.eigh(k)  # reads the lower triangle only
    quat = vectors[[3, 0, 1, 2], np.argmax(values)]
    if quat[0] < 0:
        quat *= -1
    return quat


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(4,) wxyz Hamilton product ``a * b`` (rotation ``b`` first, then ``a``)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    x = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    y = w1 * y2 + y1 * w2 + z1 * x2 - x1 * z2
    z = w1 * z2 + z1 * w2 + x1 * y2 - y1 * x2
    return np.array([w, x, y, z])


def yaw_quat(yaw: float) -> np.ndarray:
    """(4,) wxyz quaternion of a turn by ``yaw`` radians about world z, by transforms3d's static-xyz Euler
    formula (``euler2quat(0, 0, yaw)``; the task's goal orientation)."""
    return _static_xyz_quat(0.0, 0.0, yaw)


def z_turn_quat(angle: float) -> np.ndarray:
    """(4,) wxyz quaternion ``[cos(a/2), 0, 0, sin(a/2)]`` of a turn by ``angle`` radians about z, with
    NumPy's cos and sin (the skills' cup orientations)."""
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def rotation_between(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(3, 3) smallest rotation turning unit ``source`` (3,) onto unit ``target`` (3,): Rodrigues' formula
    (the identity when they are parallel, undefined when opposite)."""
    axis = np.cross(source, target)
    sin, cos = np.linalg.norm(axis), float(np.dot(source, target))
    rotation = np.eye(3)
    if sin > 1e-9:
        k = axis / sin
        skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        rotation = np.eye(3) + sin * skew + (1 - cos) * skew @ skew
    return rotation


def _static_xyz_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """transforms3d's ``euler2quat(roll, pitch, yaw, 'sxyz')``, operation for operation."""
    ci, si = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cj, sj = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    ck, sk = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    cc, cs, sc, ss = ci * ck, ci * sk, si * ck, si * sk
    quat = np.empty((4,))
    quat[0] = cj * cc + sj * ss
    quat[1] = cj * sc - sj * cs
    quat[2] = cj * ss + sj * cc
    quat[3] = cj * cs - sj * sc
    return quat
