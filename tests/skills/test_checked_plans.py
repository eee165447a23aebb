"""Checked plans (aer.skills.checked_plans) on the real planner: mplib 0.1.1 tests a carried box against
the world only, so a wrist bend that swings a held box into the arm's own base column passes its checks
(the dense check sees it), and a straight descent checks the box only when told to."""

import gymnasium as gym
import numpy as np
import pytest

from aer.skills.checked_plans import carried_box_hits_arm, path_is_clear
from aer.skills.motion import SuctionArm, cup_down_pose, cup_down_quat
from aer_tasks.envs import TASK_ID
from aer_tasks.layout import ROBOT_BASE_XYZ

BOX_SIZE_M = np.array([0.08, 0.08, 0.38])
"""A long box held by one end face, hanging along the cup axis."""


@pytest.fixture(scope="module")
def planner():
    env = gym.make(TASK_ID)
    env.reset(seed=0)
    planner = SuctionArm(env)
    planner.set_obstacles(None)
    box_in_tcp = np.eye(4)
    box_in_tcp[2, 3] = BOX_SIZE_M[2] / 2 + 0.01  # its face 1 cm past the cup's tip
    planner.carry_box(BOX_SIZE_M, box_in_tcp)
    yield planner
    env.close()


def wrist_bent(planner, turn_rad: float = 0.3) -> np.ndarray:
    """(7,) the start joints (the folded rest pose, cup down in front of the base) with joint 6 turned back
    by ``turn_rad``: from about 0.2 rad the held box swings into links 0-2."""
    qpos = planner.current_qpos().copy()
    qpos[5] -= turn_rad
    return qpos


def bend_path(planner, bent: np.ndarray) -> np.ndarray:
    """(19, 7) joint path from the current joints to ``bent``, radians."""
    start = planner.current_qpos()
    return start + np.linspace(0, 1, 20)[1:, None] * (bent - start)


def test_a_box_swung_into_the_arm_is_seen_by_the_dense_check_not_by_mplib(planner):
    mp, start, bent = planner.planner, planner.current_qpos(), wrist_bent(planner)
    assert not carried_box_hits_arm(planner, start)
    assert carried_box_hits_arm(planner, bent)
    assert mp.check_for_env_collision(mp.robot, bent, use_attach=True) == []
    assert mp.check_for_self_collision(mp.robot, bent) == []
    np.testing.assert_array_equal(planner.current_qpos(), start)  # the sim robot never moved
    assert not path_is_clear(planner, bend_path(planner, bent))
    assert path_is_clear(planner, bend_path(planner, wrist_bent(planner, turn_rad=0.1)))


def test_without_a_carried_box_the_same_bend_is_clear(planner):
    carried = planner.carried_box
    planner.carry_box(None)
    try:
        assert path_is_clear(planner, bend_path(planner, wrist_bent(planner)))
    finally:
        planner.carry_box(*carried)


def test_a_straight_descent_that_would_lower_the_carried_box_into_an_obstacle_has_no_plan(planner):
    """The cup down 30 cm above the table, a slab 5-8 cm below the held 10 cm box: an 8 cm descent pushes
    the box 3 cm into it, while the cup itself stays 8 cm above it; mplib checks the box only when told to
    (``use_attach``)."""
    carried = planner.carried_box
    box_in_tcp = np.eye(4)
    box_in_tcp[2, 3] = 0.06
    planner.carry_box(np.array([0.08, 0.08, 0.10]), box_in_tcp)
    above = np.array([ROBOT_BASE_XYZ[0] + 0.5, ROBOT_BASE_XYZ[1], 0.30])
    status, solutions = planner.planner.IK(cup_down_pose(above), planner.current_qpos())
    assert status == "Success"
    start = solutions[0][:7]
    box_bottom = above - [0, 0, 0.11]
    xs, ys, zs = np.meshgrid(*(np.arange(-0.04, 0.041, 0.01) + box_bottom[i] for i in range(2)), box_bottom[2] - np.arange(0.05, 0.081, 0.01))
    planner.set_obstacles(np.stack([xs.ravel(), ys.ravel(), zs.ravel()], 1))
    down = np.concatenate([above - [0, 0, 0.08], cup_down_quat()])
    try:
        assert not planner.plan_straight(pose_world=down, avoid_obstacles=True, start_qpos=start).ok
        assert planner.plan_straight(pose_world=down, avoid_obstacles=False, start_qpos=start).ok
        planner.carry_box(None)
        assert planner.plan_straight(pose_world=down, avoid_obstacles=True, start_qpos=start).ok
    finally:
        planner.set_obstacles(None)
        planner.carry_box(*carried)


def test_the_table_top_is_an_obstacle_where_the_camera_does_not_see_it(planner):
    """With a camera cloud of one far point, the planner still knows the table (``layout.table_top_points``):
    the cup nearly horizontal 3.6 cm above it, pointing away from the base (an intermediate release of a
    standing sugar box, validation pile 300220, where link 6 hit the table beside the base), has IK at some
    roll about the cup axis without obstacles, and at none with them; 15 cm up it has."""
    from aer_tasks.poses import rotation_to_quat

    carried = planner.carried_box
    planner.carry_box(None)
    axis = np.array([1.0, -0.05, 0.07]) / np.linalg.norm([1.0, -0.05, 0.07])
    side = np.cross(axis, [0.0, 0.0, 1.0]) / np.linalg.norm(np.cross(axis, [0.0, 0.0, 1.0]))

    def poses(z: float) -> list[np.ndarray]:
        rolls = [np.cos(a) * side + np.sin(a) * np.cross(axis, side) for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
        return [np.array([0.368, -0.434, z, *rotation_to_quat(np.column_stack([x, np.cross(axis, x), axis]))]) for x in rolls]

    try:
        planner.set_obstacles(None)
        assert any(planner.reachable(pose_world=pose) for pose in poses(0.036))
        planner.set_obstacles(np.array([[0.9, 0.5, 0.3]]))
        assert not any(planner.reachable(pose_world=pose) for pose in poses(0.036))
        assert any(planner.reachable(pose_world=pose) for pose in poses(0.15))
    finally:
        planner.set_obstacles(None)
        planner.carry_box(*carried)


def test_a_bleach_bottle_held_on_its_curved_side_hangs_clear_of_the_wrist_by_its_hull_though_its_box_overlaps_link_5():
    """Validation pile 300620: the bleach bottle held on its curved side, lifted (the joints and grasp as
    found there). Its bounding box overlaps link 5 where it hangs, so every checked path failed at its first
    step (89 'no_clear_path', no intermediate release); the bottle's convex hull, which the arm is now
    tested against, is clear of link 5 (it touches only the cup), and still hits the arm when the wrist bends
    back."""
    from aer.skills.place_motions import carried_box
    from aer_tasks import layout

    env = gym.make(TASK_ID)
    scene = {
        "format": "ae-reorient-scene", "version": 1, "asset_set": "ycb", "seed": None,
        "objects": [{"model_id": "021_bleach_cleanser", "pose": [0.5, 0.1, 0.001, 1.0, 0.0, 0.0, 0.0]}],
        "target_index": 0, "goal": {"xy": list(layout.GOAL_PAD_XY), "yaw": 0.0},
    }
    try:
        env.reset(options={"scene": scene})
        planner = SuctionArm(env)
        lifted = np.array([-0.02426, 0.946871, -0.572235, -1.047321, 1.600383, 0.516271, 0.137062])
        object_in_tcp = np.array([[-0.032317, 0.576164, -0.816695, -0.036762], [0.120372, 0.813418, 0.569089, 0.01769],
                                  [0.992203, -0.079916, -0.095642, 0.027255], [0.0, 0.0, 0.0, 1.0]])
        size, box_in_tcp, hull = carried_box(env.unwrapped, np.linalg.inv(object_in_tcp))
        planner.carry_box(size, box_in_tcp)
        assert carried_box_hits_arm(planner, lifted)
        planner.carry_box(size, box_in_tcp, hull)
        assert not carried_box_hits_arm(planner, lifted)
        assert carried_box_hits_arm(planner, lifted - np.array([0, 0, 0, 0, 0, 0.5, 0]))  # joint 6 bent back: the hull swings into the arm
    finally:
        env.close()
