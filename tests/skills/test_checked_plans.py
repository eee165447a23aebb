"""Checked plans (aer.skills.checked_plans) on the real planner: mplib 0.1.1 tests a carried box against
the world only, so a wrist bend that swings a held box into the arm's own base column passes its checks;
the dense check sees it."""

import gymnasium as gym
import numpy as np
import pytest

from aer.skills.checked_plans import carried_box_hits_arm, path_is_clear
from aer.skills.motion import SuctionMotionPlanner
from aer_tasks.envs import TASK_ID

BOX_SIZE_M = np.array([0.08, 0.08, 0.38])
"""A long box held by one end face, hanging along the cup axis."""


@pytest.fixture(scope="module")
def planner():
    env = gym.make(TASK_ID)
    env.reset(seed=0)
    planner = SuctionMotionPlanner(env)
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
