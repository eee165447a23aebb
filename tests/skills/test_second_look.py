"""The second look at a held target whose pose estimate is in doubt (``aer.skills.second_look``): which
views tell hypotheses apart, and a pitcher that the first view turned end over end, set right."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aer.skills.grasp import GraspConfig, grasp
from aer.skills.motion import MotionConfig, SuctionMotionPlanner
from aer.skills.place_config import SecondLookConfig
from aer.skills.place_motions import true_tcp_in_object
from aer.skills.second_look import look_again, view_difference
from aer.vision.heightmap import CameraFrame
from aer.vision.pose_error import pose_error
from aer.vision.pose_estimation import PoseEstimationConfig, target_pose
from aer_tasks import layout
from aer_tasks.envs import TASK_ID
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
        planner = SuctionMotionPlanner(task, MotionConfig())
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
