"""Robot skills on the real simulator: the push and the suction grasp (outcomes, never exceptions)."""

import numpy as np
import pytest

from aer.skills.grasp import GraspConfig, grasp
from aer.skills.motion import SuctionArm
from aer.skills.push import PushConfig, push
from aer.vision.heightmap import CameraFrame, obstacle_points
from aer_tasks.poses import quat_multiply, z_turn_quat

pytestmark = pytest.mark.render
FLAT = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]  # 90 deg about y: a box lies on its largest face
SUGAR_HALF_LENGTH = 0.1763 / 2  # lying flat, the sugar box's long side is along world x


def scene(objects, target_index=0):
    return {
        "format": "ae-reorient-scene", "version": 1, "asset_set": "ycb", "seed": None,
        "objects": [{"model_id": m, "pose": list(p)} for m, p in objects],
        "target_index": target_index, "goal": {"xy": [0.30, -0.56], "yaw": 0.0},
    }


@pytest.fixture(scope="module")
def env():
    import gymnasium as gym

    from aer_tasks.envs import TASK_ID

    env = gym.make(TASK_ID, num_objects=1)
    yield env
    env.close()


def start(env, objects, target_index=0):
    obs, _ = env.reset(options={"scene": scene(objects, target_index)})
    return obs, env.unwrapped, SuctionArm(env)


def obstacles(obs, task):
    robot_ids = [link.per_scene_id[0].item() for link in task.agent.robot.links]
    return obstacle_points(CameraFrame.from_observation(obs), robot_ids)


@pytest.mark.slow
@pytest.mark.parametrize("direction, along", [(0, np.array([1.0, 0.0])), (8, np.array([-1.0, 0.0]))])
def test_push_from_5cm_behind_moves_a_lone_box_10_to_20cm_along(env, direction, along):
    """The cup meets the lying sugar box's narrow end face: a round cup on a broad face lets the box turn
    and slide sideways (physics, not a bug), which the acceptance's 3 cm drift bound does not allow for."""
    centre = np.array([0.45, 0.0])
    obs, task, planner = start(env, [("004_sugar_box", [*centre, 0.0226, *FLAT])])
    before = task.objects[0].pose.p[0, :2].numpy().copy()
    outcome = push(planner, start_xy=centre - along * (SUGAR_HALF_LENGTH + 0.05), direction=direction, config=PushConfig(),
                   observe_qpos=task.agent.keyframes["observe"].qpos, obstacles=obstacles(obs, task))
    moved = task.objects[0].pose.p[0, :2].numpy() - before
    assert outcome.status == "ok", outcome
    assert 0.10 <= float(moved @ along) <= 0.20, moved
    assert abs(float(moved @ np.array([-along[1], along[0]]))) < 0.03, moved
    assert outcome.moved == (0,) and outcome.executed_length_m == pytest.approx(0.20, abs=0.02)
    assert outcome.sim_time_s > 0 and outcome.planning_time_s > 0
    arm = task.agent.robot.get_qpos()[0].numpy()
    np.testing.assert_allclose(arm, task.agent.keyframes["observe"].qpos, atol=0.05)


@pytest.mark.slow
def test_a_teleported_push_skips_the_free_moves_and_pushes_a_lone_box_as_the_simulated_push_does(env):
    """``free_motion='teleported'`` (the branching collector's measured trade, ``studies/teleport/study.py``):
    less robot time simulated, the arm back at observe, and a lone box pushed to within 2 cm of where the
    simulated push leaves it."""
    centre, along = np.array([0.45, 0.0]), np.array([1.0, 0.0])
    moved, outcomes = {}, {}
    for mode in ("simulated", "teleported"):
        obs, task, planner = start(env, [("004_sugar_box", [*centre, 0.0226, *FLAT])])
        before = task.objects[0].pose.p[0, :2].numpy().copy()
        outcomes[mode] = push(planner, start_xy=centre - along * (SUGAR_HALF_LENGTH + 0.05), direction=0, config=PushConfig(),
                              observe_qpos=task.agent.keyframes["observe"].qpos, obstacles=obstacles(obs, task), free_motion=mode)
        moved[mode] = task.objects[0].pose.p[0, :2].numpy() - before
        np.testing.assert_allclose(task.agent.robot.get_qpos()[0].numpy(), task.agent.keyframes["observe"].qpos, atol=0.05)
    assert outcomes["teleported"].status == "ok" and 0.10 <= float(moved["teleported"] @ along) <= 0.20, moved
    assert np.linalg.norm(moved["teleported"] - moved["simulated"]) < 0.02, moved
    assert outcomes["teleported"].sim_time_s < outcomes["simulated"].sim_time_s - 1.0, outcomes
    assert outcomes["teleported"].planning_time_s < outcomes["simulated"].planning_time_s, outcomes


def test_push_out_of_reach_is_an_outcome_not_an_exception(env):
    obs, task, planner = start(env, [("004_sugar_box", [0.45, 0.0, 0.0226, *FLAT])])
    outcome = push(planner, start_xy=np.array([1.3, 0.0]), direction=0, config=PushConfig(),
                   observe_qpos=task.agent.keyframes["observe"].qpos, obstacles=obstacles(obs, task))
    assert outcome.status == "no_plan_approach" and outcome.reason
    assert outcome.moved == () and outcome.sim_time_s == 0.0


def test_push_whose_segment_leaves_the_reach_is_refused_before_the_arm_moves(env):
    """The approach and the descent at 0.70 m from the base plan; the push segment to 0.90 m does not
    reach its goal (a vertical cup reaches the table only to about 0.78 m; mplib's screw plan stops short
    and says 'Success'). All three are planned first: the arm stays."""
    obs, task, planner = start(env, [("004_sugar_box", [0.45, 0.25, 0.0226, *FLAT])])
    arm_before = task.agent.robot.get_qpos()[0].numpy().copy()
    outcome = push(planner, start_xy=np.array([0.70, 0.0]), direction=0, config=PushConfig(),
                   observe_qpos=task.agent.keyframes["observe"].qpos, obstacles=obstacles(obs, task))
    assert outcome.status == "no_plan_push" and not outcome.swept and "from its goal" in outcome.reason
    assert outcome.sim_time_s == 0.0 and outcome.planning_time_s > 0 and outcome.executed_length_m == 0.0
    np.testing.assert_array_equal(task.agent.robot.get_qpos()[0].numpy(), arm_before)


@pytest.mark.slow
@pytest.mark.parametrize("ordering", ["ranked", "random"])
def test_lone_cracker_box_is_grasped_and_lifted(env, ordering):
    obs, task, planner = start(env, [("003_cracker_box", [0.45, 0.05, 0.0359, *FLAT])])
    z0 = float(task.target.pose.p[0, 2])
    outcome = grasp(planner, frame=CameraFrame.from_observation(obs), target_id=int(obs["extra"]["target_seg_id"]),
                    target_index=0, config=GraspConfig(ordering=ordering), rng=np.random.default_rng(0))
    assert outcome.ok, outcome
    assert task.agent.attached() is task.target
    assert float(task.target.pose.p[0, 2]) - z0 == pytest.approx(0.10, abs=0.015)
    task.agent.release()


@pytest.mark.slow
@pytest.mark.parametrize("xy, yaw", [((0.18, -0.18), 0.0), ((0.20, -0.12), np.pi / 2)])
def test_a_box_beside_the_base_is_grasped_where_a_pre_grasp_pose_has_no_straight_way_in(env, xy, yaw):
    """Beside the base, a pre-grasp pose can have IK and a plan while the straight approach from it crosses a
    joint limit; the approach is planned before the arm moves, so the grasp goes on with the next cup turn
    or candidate (these two poses ended 'no_plan' when the first such approach ended the grasp)."""
    obs, task, planner = start(env, [("003_cracker_box", [*xy, 0.0359, *quat_multiply(z_turn_quat(yaw), FLAT)])])
    outcome = grasp(planner, frame=CameraFrame.from_observation(obs), target_id=int(obs["extra"]["target_seg_id"]),
                    target_index=0, config=GraspConfig(), rng=np.random.default_rng(0))
    assert outcome.ok, outcome
    assert task.agent.attached() is task.target
    task.agent.release()


PITCHER_FAR = [0.955, -0.0093, 0.0561, 0.5035, -0.1743, -0.6631, 0.5258]
"""Held-out validation pile 300568's pitcher, lying 0.955 m from the robot's base: position (m), wxyz."""


@pytest.mark.slow
def test_a_pitcher_beyond_reach_at_its_centre_is_grasped_on_its_near_side(env):
    """Its best-ranked candidates have no IK for any cup turn; they no longer use up the plan attempts, so the
    grasp reaches a candidate on the side facing the robot (pile 300568 ended 'no_plan: no candidate passed IK')."""
    obs, task, planner = start(env, [("019_pitcher_base", PITCHER_FAR)])
    outcome = grasp(planner, frame=CameraFrame.from_observation(obs), target_id=int(obs["extra"]["target_seg_id"]),
                    target_index=0, config=GraspConfig(), rng=np.random.default_rng(0))
    assert outcome.ok, outcome
    assert np.linalg.norm(outcome.candidate.position[:2]) < 0.9 < np.linalg.norm(PITCHER_FAR[:2])
    task.agent.release()


@pytest.mark.slow
def test_a_hold_too_weak_for_the_box_drops_it_in_the_lift_and_says_where_it_slipped(env):
    """A 1 N hold cannot lift the 0.41 kg cracker box: the cup rises without it, and the grasp's reason
    says what the slip check saw when it let go (the box still on the table)."""
    from aer_tasks.agent import SuctionConfig

    obs, task, planner = start(env, [("003_cracker_box", [0.45, 0.05, 0.0359, *FLAT])])
    task.agent.configure_suction(SuctionConfig(hold_force_limit_n=1.0))
    try:
        outcome = grasp(planner, frame=CameraFrame.from_observation(obs), target_id=int(obs["extra"]["target_seg_id"]),
                        target_index=0, config=GraspConfig(), rng=np.random.default_rng(0))
    finally:
        task.agent.configure_suction(SuctionConfig())
    assert outcome.status == "dropped" and task.agent.attached() is None, outcome
    assert 0.01 < task.agent.last_drop.slip_m < 0.02
    assert outcome.reason.startswith("the object slipped off during the lift: slipped 1.")
    assert outcome.reason.endswith("cm in the cup while touching table"), outcome.reason


def test_fully_buried_target_is_not_grasped(env):
    target = ("004_sugar_box", [0.45, 0.0, 0.0226, *FLAT])
    cover = ("003_cracker_box", [0.45, 0.0, 0.0452 + 0.0359 + 0.003, *FLAT])
    obs, task, planner = start(env, [target, cover])
    outcome = grasp(planner, frame=CameraFrame.from_observation(obs), target_id=int(obs["extra"]["target_seg_id"]),
                    target_index=0, config=GraspConfig(), rng=np.random.default_rng(0))
    assert not outcome.ok and outcome.status == "no_candidate"
    assert task.agent.attached() is None


def test_partly_covered_target_touched_through_the_cover_reports_wrong_object(env):
    # the cover hides all but a thin strip: a grasp aimed at the strip's edge may hit the cover instead;
    # whatever happens, the outcome names it and only the target counts as success
    target = ("004_sugar_box", [0.45, 0.0, 0.0226, *FLAT])
    cover = ("003_cracker_box", [0.45 + 0.06, 0.0, 0.0452 + 0.0359 + 0.003, *FLAT])
    obs, task, planner = start(env, [target, cover])
    outcome = grasp(planner, frame=CameraFrame.from_observation(obs), target_id=int(obs["extra"]["target_seg_id"]),
                    target_index=0, config=GraspConfig(edge_margin_px=0), rng=np.random.default_rng(0))
    assert outcome.status in {"ok", "no_candidate", "no_plan", "no_contact", "no_seal", "wrong_object", "dropped"}
    assert (outcome.status == "ok") == (task.agent.attached() is task.target)
    if outcome.status == "wrong_object":
        assert outcome.attached_index == 1 and task.agent.attached() is None


@pytest.mark.slow
def test_push_and_grasp_of_a_lone_box_take_the_robot_time_of_an_arm_at_rated_speed(env):
    """The benchmark's primitives (results/benchmarks.md, "Primitives"): a push from 5 cm behind the lying
    sugar box, then a grasp of it, within issue 18's goals of simulated robot time (6 s and 4 s; at half
    of mplib's 1 rad/s limits they took 16.7 s and 8 s). Simulated time: deterministic, not a wall clock."""
    from aer.benchmark.stages import GRASP_ROBOT_TIME_GOAL_MS, PUSH_ROBOT_TIME_GOAL_MS

    centre = np.array([0.45, 0.0])
    obs, task, planner = start(env, [("004_sugar_box", [*centre, 0.0226, *FLAT])])
    pushed = push(planner, start_xy=centre - [SUGAR_HALF_LENGTH + 0.05, 0.0], direction=0, config=PushConfig(),
                  observe_qpos=task.agent.keyframes["observe"].qpos, obstacles=obstacles(obs, task))
    moved = task.objects[0].pose.p[0, :2].numpy() - centre
    assert pushed.status == "ok" and 0.16 <= moved[0] <= 0.18, (pushed, moved)
    assert 0 < pushed.sim_time_s <= PUSH_ROBOT_TIME_GOAL_MS / 1e3, pushed
    frame = CameraFrame.from_observation(task.get_obs(info={}))
    grasped = grasp(planner, frame=frame, target_id=int(obs["extra"]["target_seg_id"]), target_index=0, config=GraspConfig(),
                    rng=np.random.default_rng(0))
    assert grasped.ok and task.agent.attached() is task.target, grasped
    assert 0 < grasped.sim_time_s <= GRASP_ROBOT_TIME_GOAL_MS / 1e3, grasped
    task.agent.release()
