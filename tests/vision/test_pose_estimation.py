"""Pose estimation: synthetic partial clouds (no simulator), the oracle path, symmetries, and ICP on the
real simulator's top camera (a lone object at a known pose)."""

import time

import gymnasium as gym
import numpy as np
import pytest

from aer.config import ConfigError
from aer.vision.heightmap import CameraFrame
from aer.vision.pose_error import pose_error
from aer.vision.pose_estimation import (
    PoseEstimationConfig,
    estimate_pose,
    model_normals,
    model_points,
    target_pose,
)
from aer_tasks import layout
from aer_tasks.envs import TASK_ID
from aer_tasks.objects import bbox_min_max, yaw_symmetry
from aer_tasks.poses import pose_matrix, quat_multiply, sim_pose_matrix, z_turn_quat

TOLERANCE_M, TOLERANCE_DEG = 0.01, 5.0


LYING_FLAT = np.array([np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0])
"""90 deg about y: the canonical +z axis horizontal, the box on its largest face."""


def upper_half(model_id: str, asset_set: str, true_pose: np.ndarray, noise_m: float, seed: int = 1) -> np.ndarray:
    """(K, 3) world points: the model's upward-facing samples under ``true_pose``, with Gaussian noise."""
    points = model_points(model_id, asset_set, 4000) @ true_pose[:3, :3].T + true_pose[:3, 3]
    up = model_normals(model_id, asset_set, 4000) @ true_pose[:3, :3].T
    rng = np.random.default_rng(seed)
    return points[up[:, 2] > 0] + rng.normal(scale=noise_m, size=(int(np.count_nonzero(up[:, 2] > 0)), 3))


@pytest.mark.parametrize(
    "model_id, asset_set, quaternion, z",
    [
        ("003_cracker_box", "proxy", quat_multiply(z_turn_quat(0.4), LYING_FLAT), 0.0359),
        ("035_power_drill", "ycb", z_turn_quat(-0.7), 0.0944),
        ("021_bleach_cleanser", "ycb", z_turn_quat(2.0), 0.1253),
    ],
)
def test_icp_recovers_a_synthetic_upper_half_with_1mm_noise(model_id, asset_set, quaternion, z):
    true_pose = pose_matrix(np.array([0.55, -0.05, z]), quaternion)
    estimate = estimate_pose(upper_half(model_id, asset_set, true_pose, 0.001), model_id, asset_set)
    translation, rotation = pose_error(estimate.matrix, true_pose, model_id, asset_set)
    assert estimate.ok and estimate.method == "icp", estimate.reason
    assert translation < TOLERANCE_M and rotation < TOLERANCE_DEG, (translation, rotation)
    assert estimate.rmse_m < 0.003 and estimate.inlier_fraction > 0.9


def test_colour_decides_up_or_down_where_the_geometry_is_symmetric():
    """A lying box's upward faces mirrored through its mid-plane: the cloud is the same upside down, so
    geometry alone must guess, and does guess wrong in some poses. The colours, rendered greyish (half
    mixed with grey, as white light does), decide: every pose right side up, each 'resolved'."""
    from aer.vision.pose_estimation import _model_samples

    wrong = {"depth only": 0, "depth and colour": 0}
    for model_id, z in (("003_cracker_box", 0.0359), ("004_sugar_box", 0.0232)):
        points, normals, _, chroma = _model_samples(model_id, "ycb", 4000)
        top, bottom = chroma[points[:, 2] > 0.01].mean(0), chroma[points[:, 2] < -0.01].mean(0)
        for k, yaw in enumerate(np.linspace(-3.0, 3.0, 8)):
            true_pose = pose_matrix(np.array([0.55, -0.05, z]), quat_multiply(z_turn_quat(yaw), LYING_FLAT))
            seen = points[normals @ true_pose[2, :3] > 0]
            seen = np.concatenate([seen, seen * [1.0, 1.0, -1.0]])
            cloud = seen @ true_pose[:3, :3].T + true_pose[:3, 3] + np.random.default_rng(k).normal(scale=0.001, size=seen.shape)
            rgb = 255 * (0.5 / 3 + 0.5 * np.where(seen[:, 2:] > 0, top, bottom))
            for label, colours in (("depth only", None), ("depth and colour", rgb)):
                estimate = estimate_pose(cloud, model_id, "ycb", colours=colours)
                wrong[label] += int(estimate.matrix[:3, 2] @ true_pose[:3, 2] < 0)
                assert colours is None or estimate.appearance == "resolved", (model_id, yaw, estimate.appearance)
    assert wrong["depth only"] > 0 and wrong["depth and colour"] == 0, wrong


def test_too_few_points_is_a_failed_estimate_not_an_error():
    estimate = estimate_pose(np.zeros((5, 3)), "003_cracker_box", "proxy")
    assert not estimate.ok and "5 visible points" in estimate.reason
    assert np.isnan(estimate.matrix).all() and estimate.num_points == 5


def test_pose_error_is_modulo_the_class_symmetries():
    base = pose_matrix(np.array([0.5, 0.0, 0.1]), z_turn_quat(0.3))
    half_turn = pose_matrix(np.array([0.5, 0.0, 0.1]), z_turn_quat(0.3 + np.pi))
    quarter_turn = pose_matrix(np.array([0.5, 0.0, 0.1]), z_turn_quat(0.3 + np.pi / 2))
    flipped = pose_matrix(np.array([0.5, 0.0, 0.1]), quat_multiply(z_turn_quat(0.3), [0.0, 1.0, 0.0, 0.0]))
    assert pose_error(half_turn, base, "003_cracker_box") == pytest.approx((0.0, 0.0), abs=1e-4)
    assert pose_error(flipped, base, "003_cracker_box")[1] == pytest.approx(0.0, abs=1e-4)
    assert pose_error(quarter_turn, base, "003_cracker_box")[1] == pytest.approx(90.0, abs=1e-4)
    assert pose_error(quarter_turn, base, "036_wood_block")[1] == pytest.approx(0.0, abs=1e-4)
    assert pose_error(half_turn, base, "019_pitcher_base", "ycb")[1] == pytest.approx(180.0, abs=1e-4)
    assert pose_error(half_turn, base, "006_mustard_bottle", "ycb")[1] == pytest.approx(0.0 if yaw_symmetry("006_mustard_bottle", "ycb") == 2 else 180.0, abs=1e-4)
    assert pose_error(quarter_turn, base, "006_mustard_bottle", "proxy")[1] == pytest.approx(0.0, abs=1e-4)
    assert pose_error(flipped, base, "006_mustard_bottle", "proxy")[1] == pytest.approx(0.0, abs=1e-4)
    moved = base.copy()
    moved[:3, 3] += [0.003, 0.004, 0.0]
    assert pose_error(moved, base, "035_power_drill") == pytest.approx((0.005, 0.0), abs=1e-6)


def blank_frame(target_pixels: int) -> CameraFrame:
    """A 32 x 32 frame 1 m above the table whose first ``target_pixels`` pixels belong to actor 7."""
    segmentation = np.zeros((32, 32), np.int32)
    segmentation.reshape(-1)[:target_pixels] = 7
    return CameraFrame(
        depth_m=np.ones((32, 32), np.float32),
        rgb=np.zeros((32, 32, 3), np.uint8),
        segmentation=segmentation,
        intrinsic=np.array([[30.0, 0.0, 16.0], [0.0, 30.0, 16.0], [0.0, 0.0, 1.0]]),
        world_to_cam=np.array([[0.0, -1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.5], [0.0, 0.0, -1.0, 1.0]]),
    )


def test_oracle_returns_the_true_pose_and_needs_one():
    oracle = PoseEstimationConfig(method="oracle")
    true_pose = pose_matrix(np.array([0.6, 0.05, 0.04]), z_turn_quat(0.4))
    estimate = target_pose(oracle, blank_frame(40), 7, "003_cracker_box", "proxy", true_pose)
    assert estimate.ok and estimate.method == "oracle" and estimate.num_points == 40
    np.testing.assert_array_equal(estimate.matrix, true_pose)
    with pytest.raises(ValueError, match="oracle"):
        target_pose(oracle, blank_frame(40), 7, "003_cracker_box", "proxy", None)


def test_icp_on_a_hidden_target_flags_the_estimate_as_failed():
    estimate = target_pose(PoseEstimationConfig(), blank_frame(3), 7, "003_cracker_box", "proxy", None)
    assert not estimate.ok and estimate.num_points == 3


@pytest.mark.parametrize(
    "field, value",
    [("method", "magic"), ("hypothesis_points", 10_000), ("candidates", 0), ("max_rmse_m", 0.0), ("min_points", 2)],
)
def test_config_range_checks(field, value):
    with pytest.raises(ConfigError, match=field):
        PoseEstimationConfig(**{field: value})


# ---------------------------------------------------------------- real simulator
@pytest.fixture(scope="module")
def env():
    env = gym.make(TASK_ID, num_objects=1)
    yield env
    env.close()


def lone_object(model_id: str, pose) -> dict:
    return {
        "format": "ae-reorient-scene",
        "version": 1,
        "asset_set": "ycb",
        "seed": None,
        "objects": [{"model_id": model_id, "pose": [float(v) for v in pose]}],
        "target_index": 0,
        "goal": {"xy": list(layout.GOAL_PAD_XY), "yaw": 0.0},
    }


@pytest.mark.render
@pytest.mark.slow
@pytest.mark.parametrize(
    "model_id, position, quaternion",
    [
        ("003_cracker_box", (0.60, 0.05, 0.0364), quat_multiply(z_turn_quat(0.4), LYING_FLAT)),
        ("006_mustard_bottle", (0.45, -0.12, 0.0963), z_turn_quat(1.0)),
        ("035_power_drill", (0.50, 0.10, 0.0949), z_turn_quat(-0.7)),
    ],
)
def test_icp_recovers_a_lone_object_seen_by_the_top_camera(env, model_id, position, quaternion):
    obs, _ = env.reset(options={"scene": lone_object(model_id, [*position, *quaternion])})
    actor = env.unwrapped.objects[0]
    true_pose = sim_pose_matrix(actor.pose)
    frame = CameraFrame.from_observation(obs)
    seg_id = int(obs["extra"]["target_seg_id"])
    start = time.perf_counter()
    estimate = target_pose(PoseEstimationConfig(), frame, seg_id, model_id, "ycb", true_pose)
    elapsed = time.perf_counter() - start
    translation, rotation = pose_error(estimate.matrix, true_pose, model_id, "ycb")
    print(f"{model_id}: {estimate.num_points} points, {translation * 1e3:.2f} mm, {rotation:.2f} deg, "
          f"rmse {estimate.rmse_m * 1e3:.2f} mm, {elapsed * 1e3:.0f} ms")
    assert estimate.ok, estimate.reason
    assert translation < TOLERANCE_M and rotation < TOLERANCE_DEG, (translation, rotation)


FACE_DOWN = {
    "big face, top to +x": (0.0, 90.0), "big face, top to -x": (0.0, -90.0), "narrow side, top to -y": (90.0, 0.0),
    "narrow side, top to +y": (-90.0, 0.0), "on its top": (180.0, 0.0),
}
"""A box's five resting poses with its top (model +z) not up: (turn about x, turn about y), degrees."""


@pytest.mark.render
@pytest.mark.slow
@pytest.mark.parametrize("model_id", ["003_cracker_box", "004_sugar_box"])
def test_colour_tells_a_box_top_from_its_bottom_in_every_face_down_pose(env, model_id):
    """The box's geometry is the same upside down; its two-tone print is not. In each pose (and turned
    about z by a seeded yaw) the estimate's up axis must agree with the truth's, and the estimate must say
    colour decided ('resolved') or that geometry alone already did ('none')."""
    from scipy.spatial.transform import Rotation

    lo, hi = bbox_min_max(model_id, "ycb")
    rng = np.random.default_rng(7)
    verdicts = []
    for name, (about_x, about_y) in FACE_DOWN.items():
        rotation = Rotation.from_euler("z", rng.uniform(-np.pi, np.pi)) * Rotation.from_euler("xy", [about_x, about_y], degrees=True)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        position = [rng.uniform(0.42, 0.55), rng.uniform(-0.08, 0.08), 0.002 - rotation.apply(corners)[:, 2].min()]
        obs, _ = env.reset(options={"scene": lone_object(model_id, [*position, *rotation.as_quat(scalar_first=True)])})
        true_pose = sim_pose_matrix(env.unwrapped.objects[0].pose)
        estimate = target_pose(PoseEstimationConfig(), CameraFrame.from_observation(obs), int(obs["extra"]["target_seg_id"]), model_id, "ycb")
        verdicts.append((name, estimate.appearance, round(float(estimate.matrix[:3, 2] @ true_pose[:3, 2]), 3)))
    print(model_id, verdicts)
    assert all(up > 0.95 for *_, up in verdicts), verdicts
    assert all(appearance in ("resolved", "none") for _, appearance, _ in verdicts), verdicts


@pytest.fixture(scope="module")
def pile_env():
    env = gym.make(TASK_ID)  # the evaluation's 12-object piles
    yield env
    env.close()


@pytest.mark.render
@pytest.mark.slow
@pytest.mark.parametrize("seed", [300211, 300218])
def test_a_pitcher_lying_in_a_pile_is_not_turned_end_over_end(pile_env, seed):
    """Validation piles whose target pitcher lies on its side: the coarse ranking of the 24 PCA hypotheses
    drops the right fit (19th on pile 300211), and refining only the best 12 turned the pitcher 176-179 deg
    (placed upside down); refining all of them (the default) finds it."""
    obs, _ = pile_env.reset(seed=seed)
    task = pile_env.unwrapped
    model_id = task.model_ids[task.target_index]
    assert model_id == "019_pitcher_base"
    frame, seg_id = CameraFrame.from_observation(obs), int(obs["extra"]["target_seg_id"])
    estimate = target_pose(PoseEstimationConfig(), frame, seg_id, model_id, "ycb")
    translation, rotation = pose_error(estimate.matrix, sim_pose_matrix(task.target.pose), model_id, "ycb")
    assert estimate.ok, estimate.reason
    assert translation < TOLERANCE_M and rotation < TOLERANCE_DEG, (translation, rotation)
