"""Pose conversions (aer_tasks.poses): conventions, round trips, and the closed forms bit for bit equal to the
transforms3d functions they reproduce (episode outcomes depend on the last bit)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aer_tasks import poses

RNG_SEED = 0
SAMPLES = 2000


def random_quats(n: int, dtype=np.float64) -> np.ndarray:
    """(n, 4) unit wxyz quaternions, uniform on SO(3)."""
    q = np.random.default_rng(RNG_SEED).normal(size=(n, 4))
    return (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(dtype)


def same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def test_pose_matrix_is_wxyz_and_round_trips_through_pose7():
    quarter_about_z = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]
    matrix = poses.pose_matrix([0.1, 0.2, 0.3], quarter_about_z)
    np.testing.assert_allclose(matrix[:3, :3] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_array_equal(matrix[:3, 3], [0.1, 0.2, 0.3])
    for q in random_quats(50):
        seven = poses.pose7(poses.pose_matrix([0.1, 0.2, 0.3], q))
        assert abs(abs(seven[3:] @ q) - 1.0) < 1e-12  # the same rotation, either sign


def test_scipy_and_closed_form_conversions_agree_to_rounding():
    for q in random_quats(50):
        closed = poses.pose_matrix(np.zeros(3), q)[:3, :3]
        np.testing.assert_allclose(poses.quat_to_rotation(q), closed, atol=1e-12)
        np.testing.assert_allclose(poses.sim_quat_to_rotation(q), closed, atol=1e-12)
        assert abs(abs(poses.nearest_quat(closed) @ q) - 1.0) < 1e-12
    yaw = 0.7
    np.testing.assert_allclose(poses.yaw_quat(yaw), poses.z_turn_quat(yaw), atol=1e-15)
    np.testing.assert_allclose(poses.quat_to_rotation(poses.yaw_quat(yaw)), poses.yaw_rotation(yaw), atol=1e-12)
    assert poses.quat_yaw(poses.yaw_quat(yaw)) == pytest.approx(yaw, abs=1e-12)
    up = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    np.testing.assert_allclose(poses.rotation_aligning(up, [0.0, 0.0, 1.0]) @ up, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(poses.rotation_between(up, np.array([0.0, 0.0, 1.0])) @ up, [0, 0, 1], atol=1e-12)


def test_closed_forms_equal_transforms3d_bit_for_bit():
    euler = pytest.importorskip("transforms3d.euler")
    quaternions = pytest.importorskip("transforms3d.quaternions")
    rng = np.random.default_rng(RNG_SEED)
    for yaw in [0.0, np.pi, -np.pi, *rng.uniform(-4 * np.pi, 4 * np.pi, SAMPLES)]:
        assert same_bits(poses.yaw_quat(yaw), euler.euler2quat(0.0, 0.0, yaw))
    for dtype in (np.float32, np.float64):
        for q in random_quats(SAMPLES, dtype):
            assert same_bits(poses.sim_quat_to_rotation(q), quaternions.quat2mat(q))
    for a, b in zip(random_quats(SAMPLES), random_quats(SAMPLES + 1)[1:]):
        assert same_bits(poses.quat_multiply(a, b), quaternions.qmult(a, b))
        matrix = Rotation.from_quat(a, scalar_first=True).as_matrix()
        assert same_bits(poses.nearest_quat(matrix), quaternions.mat2quat(matrix))
