"""The second look at a held target whose pose estimate is in doubt (``aer.skills.second_look``): which
views tell hypotheses apart, a pitcher that the first view turned end over end, set right, and an estimate
without doubt checked after the lift."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aer.skills.grasp import GraspConfig, grasp
from aer.skills.motion import MotionConfig, SuctionArm
from aer.skills.place_config import SecondLookConfig
from aer.skills.place_motions import true_tcp_in_object
from aer.skills.second_look import estimate_in_cup, look_again, settle_estimate, view_difference
from aer.vision.heightmap import CameraFrame
from aer.vision.pose_error import pose_error
from aer.vision.pose_estimation import PoseEstimationConfig, target_pose
from aer_tasks import layout
from aer_tasks.envs import TASK_ID
from aer_tasks.objects import bbox_min_max
from aer_tasks.poses import sim_pose_matrix

CAMERA = np.asarray(layout.CAMERA_EYE)


def lying(turn_about_model_z_deg: float = 0.0, tilt_deg: float = 0.0) -> np.ndarray:
    """(4, 4) an object lying on its side 0.4 m under the camera, its z axis along the world y axis, turned
    about its own z axis, then tilted about the world y axis (the second look's turns about the axis that
    relates the two hypotheses)."""
    pose = np.eye(4)
    on_side = Rotation.from_euler("y", tilt_deg, degrees=True).as_matrix() @ Rotation.from_euler("x", 90, degrees=True).as_matrix()
    pose[:3, :3] = on_side @ Rotation.from_euler("z", turn_about_model_z_deg, degrees=True).as_matrix()
    pose[:3, 3] = [0.55, 0.0, 0.4]
    return pose


def test_a_view_tells_nothing_apart_from_itself_and_an_end_over_end_pitcher_from_the_side():
    same = view_difference([lying(), lying()], "019_pitcher_base", "ycb", CAMERA)
    flipped = [view_difference([lying(tilt_deg=t), lying(180, tilt_deg=t)], "019_pitcher_base", "ycb", CAMERA) for t in (0, 90)]
    assert same == 0.0
    assert min(flipped) > SecondLookConfig().min_difference_m, flipped


def test_a_one_colour_mustard_bottle_looks_the_same_front_and_back_turned_about_its_axis():
    """The mustard bottle of the shipped YCB set is one colour, and its mesh turned 180 deg about its long
    axis lies within a few millimetres of itself: no turn about that axis is worth a motion. That half turn
    is a symmetry of this mesh (``aer_tasks.objects.yaw_symmetry``), which the goal counts as the same pose."""
    turns = (0, 60, -60, 90, -90)
    differences = [view_difference([lying(tilt_deg=t), lying(180, tilt_deg=t)], "006_mustard_bottle", "ycb", CAMERA) for t in turns]
    assert max(differences) < SecondLookConfig().min_difference_m, differences


@pytest.mark.render
@pytest.mark.slow
def test_a_pitcher_turned_end_over_end_by_the_first_view_is_set_right_by_a_turned_second_look():
    """Validation pile 300281: the pitcher lies on its side, and the top view fits it as well turned end
    over end (rival within 0.1 mm RMSE) as the right way, and picks the wrong one (178 deg off). After the
    grasp, the turned look gives the grasp in the object's frame within 1 cm and 10 deg of the truth."""
    env = gym.make(TASK_ID)
    try:
        obs, _ = env.reset(seed=300281)
        task = env.unwrapped
        model_id = task.model_ids[task.target_index]
        frame, seg_id = CameraFrame.from_observation(obs), int(obs["extra"]["target_seg_id"])
        estimate = target_pose(PoseEstimationConfig(), frame, seg_id, model_id, "ycb")
        assert model_id == "019_pitcher_base" and estimate.in_doubt and estimate.rivals
        assert pose_error(estimate.matrix, sim_pose_matrix(task.target.pose), model_id, "ycb")[1] > 150  # the doubt is real
        planner = SuctionArm(task, MotionConfig())
        outcome = grasp(planner, frame=frame, target_id=seg_id, target_index=task.target_index, config=GraspConfig(),
                        rng=np.random.default_rng(0), object_pose=estimate.matrix)
        assert outcome.ok, outcome
        outcome, verdict = look_again(planner, outcome, estimate, target_id=seg_id, asset_set="ycb", pose_config=PoseEstimationConfig(),
                                     config=SecondLookConfig())
        error = np.linalg.inv(true_tcp_in_object(task)) @ outcome.tcp_in_object
        assert verdict == "resolved_by_turn", verdict
        assert np.linalg.norm(error[:3, 3]) < 0.01 and np.degrees(Rotation.from_matrix(error[:3, :3]).magnitude()) < 10, error
    finally:
        env.close()


@pytest.mark.render
@pytest.mark.slow
@pytest.mark.parametrize(("seed", "wrong_fits", "off_deg"), [(300562, 1, 20.0), (300602, 4, 60.0)])
def test_an_in_cup_estimate_in_doubt_is_settled_by_the_turned_look(seed, wrong_fits, off_deg):
    """A grasp made without an estimate (the grasp-time one failed) holds a lying pitcher, and the in-cup
    view fits it with rivals. Validation pile 300562: that fit 27.9 deg off was taken as it was (placed 28
    deg off). Pile 300602: all four fits are 87-179 deg off (placed 87 deg off when the turned look chose
    only among them); the turned view's own fit joins the contest. Settled by the turned look, the grasp
    is within 1 cm and 5 deg of the truth on both."""
    env = gym.make(TASK_ID)
    try:
        obs, _ = env.reset(seed=seed)
        task = env.unwrapped
        model_id, seg_id = task.model_ids[task.target_index], int(obs["extra"]["target_seg_id"])
        planner = SuctionArm(task, MotionConfig())
        outcome = grasp(planner, frame=CameraFrame.from_observation(obs), target_id=seg_id, target_index=task.target_index,
                        config=GraspConfig(), rng=np.random.default_rng(0))
        assert model_id == "019_pitcher_base" and outcome.ok and outcome.tcp_in_object is None, outcome
        in_cup = target_pose(PoseEstimationConfig(), CameraFrame.capture(task), seg_id, model_id, "ycb")
        fits = (in_cup.matrix, *in_cup.rivals)[:wrong_fits]
        assert in_cup.in_doubt and len(fits) == wrong_fits  # the doubt is real, and these fits are off:
        assert min(pose_error(fit, sim_pose_matrix(task.target.pose), model_id, "ycb")[1] for fit in fits) > off_deg
        outcome, verdict = estimate_in_cup(planner, outcome, target_id=seg_id, asset_set="ycb", pose_config=PoseEstimationConfig(),
                                           config=SecondLookConfig())
        error = np.linalg.inv(true_tcp_in_object(task)) @ outcome.tcp_in_object
        assert verdict == "resolved_by_turn", verdict
        assert np.linalg.norm(error[:3, 3]) < 0.01 and np.degrees(Rotation.from_matrix(error[:3, :3]).magnitude()) < 5, error
    finally:
        env.close()


@pytest.mark.render
def test_an_estimate_90_deg_off_is_corrected_by_the_view_after_the_lift_with_or_without_doubt_and_a_right_one_refined():
    """Validation pile 300279: the top view of the pile fitted a sugar box lying on its side as standing
    (88 deg off) with no rival and colour 'resolved', and the box was released on its side; pile 300411: the
    same for a cracker box whose colour was in doubt, and the look after the lift kept the twin of that fit
    its colours picked (every twin of it is 90 deg off). A lone sugar box on its big face, grasped with that
    kind of estimate (the truth turned 90 deg about a horizontal model axis), without doubt or in doubt by
    colour only: the estimate is settled (:func:`settle_estimate`) with the grasp in the object's frame
    within 1 cm and 10 deg of the truth. One 30 deg off is not replaced by the lifted view's fit (one view
    against one view, pile 300442) but settled by the turned look, as closely. Grasped with its own estimate
    from the top camera, the lifted view's fit agrees and replaces it, closer to the truth."""
    env = gym.make(TASK_ID)
    try:
        task = env.unwrapped
        for off_deg, doubt in ((90, "none"), (90, "colour"), (30, "none"), (0, "none")):
            obs = reset_lone_sugar_box(env)
            frame, seg_id = CameraFrame.from_observation(obs), int(obs["extra"]["target_seg_id"])
            estimate = target_pose(PoseEstimationConfig(), frame, seg_id, "004_sugar_box", "ycb")
            assert estimate.ok and not estimate.in_doubt, estimate
            if off_deg:
                turned = sim_pose_matrix(task.target.pose)
                turned[:3, :3] = turned[:3, :3] @ Rotation.from_euler("x", off_deg, degrees=True).as_matrix()
                estimate = dataclasses.replace(estimate, matrix=turned, appearance="ambiguous" if doubt == "colour" else estimate.appearance)
            planner = SuctionArm(task, MotionConfig())
            outcome = grasp(planner, frame=frame, target_id=seg_id, target_index=task.target_index, config=GraspConfig(),
                            rng=np.random.default_rng(0), object_pose=estimate.matrix)
            assert outcome.ok, outcome
            checked, verdict = settle_estimate(planner, outcome, estimate, target_id=seg_id, asset_set="ycb",
                                               pose_config=PoseEstimationConfig(), config=SecondLookConfig())
            error = np.linalg.inv(true_tcp_in_object(task)) @ checked.tcp_in_object
            if off_deg:
                assert verdict == {90: "corrected_after_lift", 30: "resolved_by_turn"}[off_deg], (off_deg, doubt, verdict)
                assert np.linalg.norm(error[:3, 3]) < 0.01 and np.degrees(Rotation.from_matrix(error[:3, :3]).magnitude()) < 10, (off_deg, doubt, error)
            else:  # agreed with, and replaced by the lifted view's closer fit (grasp-time 2.4 mm / 1.5 deg, checked 0.5 mm / 0.1 deg)
                assert verdict == estimate.appearance
                assert np.linalg.norm(error[:3, 3]) < 0.002 and np.degrees(Rotation.from_matrix(error[:3, :3]).magnitude()) < 1, error
                unsure, _ = settle_estimate(planner, outcome, estimate, target_id=seg_id, asset_set="ycb", pose_config=PoseEstimationConfig(),
                                            config=SecondLookConfig(refit_min_points=10**6))  # a fit on too few points (pile 300590: 62) is not taken
                assert np.array_equal(unsure.tcp_in_object, outcome.tcp_in_object)
    finally:
        env.close()


@pytest.mark.render
def test_an_agreeing_lifted_fit_stuck_off_the_truth_is_refined_from_the_grasps_frame_on_its_view():
    """Validation pile 300593: the lifted view's fit of a cracker box agreed with the grasp-time estimate
    (2.5 mm / 1.1 deg off) and replaced it, but sat in a local minimum of that view, 9.0 mm / 4.0 deg off
    (2.51 mm RMS, the truth 2.03 mm): the box was placed 2.2 cm off its goal. On a lone sugar box's real
    lifted view, a fit standing for such a minimum (the truth moved 9 mm along the box and turned 4 deg)
    no longer replaces the grasp's frame as it is: refined on the view from the grasp's frame too, the
    grasp ends within 2 mm and 1 deg of the truth."""
    from aer.skills.second_look import _lifted_fit, _weigh_lifted_fit

    env = gym.make(TASK_ID)
    try:
        task = env.unwrapped
        obs = reset_lone_sugar_box(env)
        frame, seg_id = CameraFrame.from_observation(obs), int(obs["extra"]["target_seg_id"])
        estimate = target_pose(PoseEstimationConfig(), frame, seg_id, "004_sugar_box", "ycb")
        planner = SuctionArm(task, MotionConfig())
        outcome = grasp(planner, frame=frame, target_id=seg_id, target_index=task.target_index, config=GraspConfig(),
                        rng=np.random.default_rng(0), object_pose=estimate.matrix)
        assert estimate.ok and not estimate.in_doubt and outcome.ok, (estimate, outcome)
        fit, view = _lifted_fit(task, seg_id, "ycb", PoseEstimationConfig())
        stuck = sim_pose_matrix(task.target.pose)
        stuck[:3, 3] += stuck[:3, 2] * 0.009  # along the box's long (model z) axis
        stuck[:3, :3] = stuck[:3, :3] @ Rotation.from_euler("x", 4, degrees=True).as_matrix()
        checked, verdict = _weigh_lifted_fit(planner, outcome, estimate, dataclasses.replace(fit, matrix=stuck), view, estimate.appearance,
                                             seg_id, "ycb", PoseEstimationConfig(), SecondLookConfig())
        error = np.linalg.inv(true_tcp_in_object(task)) @ checked.tcp_in_object
        assert verdict == estimate.appearance and fit.num_points >= SecondLookConfig().refit_min_points
        assert np.linalg.norm(error[:3, 3]) < 0.002 and np.degrees(Rotation.from_matrix(error[:3, :3]).magnitude()) < 1, error
    finally:
        env.close()


def reset_lone_sugar_box(env) -> dict:
    """Reset to one sugar box lying on its big face (model z along world x) under the camera; the observation."""
    rotation = Rotation.from_euler("z", 20, degrees=True) * Rotation.from_euler("y", 90, degrees=True)
    lo, hi = bbox_min_max("004_sugar_box", "ycb")
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    scene = {
        "format": "ae-reorient-scene", "version": 1, "asset_set": "ycb", "seed": None,
        "objects": [{"model_id": "004_sugar_box", "pose": [0.5, 0.02, 0.002 - rotation.apply(corners)[:, 2].min(), *rotation.as_quat(scalar_first=True)]}],
        "target_index": 0, "goal": {"xy": list(layout.GOAL_PAD_XY), "yaw": 0.0},
    }
    return env.reset(options={"scene": scene})[0]


@pytest.mark.render
@pytest.mark.slow
def test_a_lifted_view_of_few_points_does_not_correct_the_grasp_time_estimate(tmp_path):
    """Validation pile 300682, the whole episode (one random push, then the grasp): the sugar box is held by
    its big face, and the view after the lift shows 98 of its points, whose colours picked a fit 88 deg off
    over the grasp-time estimate (0.2 deg off): 'corrected_after_lift', placed 179 deg off its goal. A view
    that small no longer corrects an estimate (at most it raises a doubt for the turned look): placed."""
    from aer.evaluation.runner import EvalConfig, run_episode

    config = EvalConfig(method="random", first_seed=300682, episodes=1, out_dir=tmp_path)
    record = run_episode(config, {"episode": 0, "seed": 300682})
    assert record["target_model"] == "004_sugar_box" and record["pushes"] == 1, record
    assert record["pose_appearance"] != "corrected_after_lift" and record["success"], record


@pytest.mark.render
@pytest.mark.slow
def test_a_pitcher_estimated_half_turned_about_its_axis_without_doubt_is_caught_after_the_lift(tmp_path):
    """Validation pile 300655, the whole episode: the grasp-time estimate of the pitcher, 178.5 deg off about
    its own axis, had no rival, and the lifted view's own fit (98 deg off) lost to it, so it was placed 171
    deg off. Its half turn, contested on the lifted view too, fits as well (5.90 mm^2 against 7.45): a doubt,
    which the turned look settles; placed."""
    from aer.evaluation.runner import EvalConfig, run_episode

    record = run_episode(EvalConfig(method="random", first_seed=300655, episodes=1, out_dir=tmp_path), {"episode": 0, "seed": 300655})
    assert record["target_model"] == "019_pitcher_base", record
    assert record["pose_appearance"] == "resolved_by_turn" and record["success"], record
