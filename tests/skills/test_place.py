"""Reorientation and placement (aer.skills.place) on the real simulator: a lone box in each pose with its top
not up is placed upright at the goal from its pose estimate, directly or through an intermediate release;
an unreachable goal is an outcome."""

import numpy as np
import pytest
import sapien
from scipy.spatial.transform import Rotation

from aer.config import ConfigError
from aer.skills.grasp import GraspConfig, grasp
from aer.skills.place import PlaceConfig, lift_clear, place
from aer.skills.place_config import SecondLookConfig
from aer.skills.place_intermediate import top_face_tcp
from aer.skills.place_motions import PlaceTally, retreat, return_to_observe, seg_id, tcp_pose, true_tcp_in_object
from aer.skills.second_look import estimate_in_cup, settle_estimate
from aer.skills.settle import settle_table
from aer.vision.heightmap import CameraFrame
from aer.vision.pose_estimation import PoseEstimationConfig
from aer.vision.pose_estimation import target_pose as estimate_target_pose
from aer_tasks import layout
from aer_tasks.agent import SuctionConfig
from aer_tasks.objects import bbox_min_max
from aer_tasks.poses import quat_to_rotation, rotation_to_quat, sim_pose_matrix

ON_BIG_FACE = Rotation.from_euler("y", 90, degrees=True)
"""Model z -> world x: a box lying on its largest face."""
ON_NARROW_FACE = Rotation.from_euler("x", 90, degrees=True)
"""Model z -> world -y: a box lying on a narrow side, its base facing +y."""
FACE_DOWN = {
    "big face, top to +x": Rotation.from_euler("y", 90, degrees=True),
    "big face, top to -x": Rotation.from_euler("y", -90, degrees=True),
    "narrow side, top to -y": Rotation.from_euler("x", 90, degrees=True),
    "narrow side, top to +y": Rotation.from_euler("x", -90, degrees=True),
    "on its top": Rotation.from_euler("x", 180, degrees=True),
}
"""A box's five resting poses with its top (model +z) not up."""
CLASSES = ("003_cracker_box", "004_sugar_box")
PLACE_STATUSES = {"ok", "no_grasp", "goal_occupied", "goal_unreachable", "no_intermediate", "regrasp_failed", "pose_estimation_failed", "dropped", "placed_off_goal"}
SEEDS = range(5)


@pytest.fixture(scope="module")
def env():
    import gymnasium as gym

    from aer_tasks.envs import TASK_ID

    env = gym.make(TASK_ID)
    for model_id in CLASSES:  # built in a subprocess when missing, so this env's history never depends on the cache
        settle_table(model_id, "ycb", PlaceConfig().intermediate_clearance_m)
    yield env
    env.close()


@pytest.fixture(scope="module")
def config():
    return PlaceConfig()


def reset_lone_box(env, model_id: str, lying: Rotation, seed: int, goal_xy=layout.GOAL_PAD_XY, max_yaw=np.pi, goal_yaw=0.0):
    """Reset to one box lying on the table at a seeded xy and yaw; returns a planner for it."""
    from aer.skills.motion import SuctionArm

    rng = np.random.default_rng(seed)
    rotation = Rotation.from_euler("z", rng.uniform(-max_yaw, max_yaw)) * lying
    lo, hi = bbox_min_max(model_id, "ycb")
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    z = 0.002 - rotation.apply(corners)[:, 2].min()
    xy = [rng.uniform(0.42, 0.55), rng.uniform(-0.08, 0.08)]
    quat = rotation.as_quat(scalar_first=True)
    scene = {
        "format": "ae-reorient-scene", "version": 1, "asset_set": "ycb", "seed": None,
        "objects": [{"model_id": model_id, "pose": [*xy, z, *quat]}],
        "target_index": 0, "goal": {"xy": list(goal_xy), "yaw": goal_yaw},
    }
    env.reset(options={"scene": scene})
    return SuctionArm(env)


def suction(planner, tcp: np.ndarray) -> np.ndarray | None:
    """Test-side grasp: approach ``tcp`` (4, 4) along the cup axis (as fast as the grasp primitive's approach),
    stop on contact, activate, lift 10 cm.

    Returns the TCP's (4, 4) world pose when the cup sealed, or None if the grasp failed."""
    task = planner.base_env
    axis = tcp[:3, 2]
    quat = rotation_to_quat(tcp[:3, :3])
    plan = planner.plan_to_pose(pose_world=np.concatenate([tcp[:3, 3] - 0.06 * axis, quat]), avoid_obstacles=False)
    if not plan.ok:
        return None
    planner.execute(plan)
    descent = planner.plan_straight(pose_world=np.concatenate([tcp[:3, 3] + 0.015 * axis, quat]), max_tcp_speed_m_s=GraspConfig().approach_speed_m_s)
    for qpos in descent.trajectory:
        planner.step(qpos)
        if task.agent.is_contacting(task.target):
            planner.step(qpos)
            break
    if task.agent.activate([task.target]) is not task.target:
        return None
    sealed = sim_pose_matrix(task.agent.tcp.pose)
    planner.execute(planner.plan_straight(pose_world=np.concatenate([tcp[:3, 3] + [0.0, 0.0, 0.10], quat])))
    return sealed if task.agent.attached() is task.target else None


def grasp_oracle(planner, tcp: np.ndarray) -> np.ndarray:
    """Grasp at ``tcp`` and return the grasp in the target's frame from the simulator's true pose (the
    oracle): for the tests about the release and the regrasp, not about the estimate (``grasp_estimated``)."""
    assert suction(planner, tcp) is not None, "test grasp failed"
    return true_tcp_in_object(planner.base_env)


def target_pose(task) -> np.ndarray:
    return sim_pose_matrix(task.target.pose)


def base_face_tcp(task) -> np.ndarray:
    """(4, 4) TCP pose at the centre of the box's base (model -z face), cup axis into it, cup roll down."""
    pose = target_pose(task)
    lo, _ = bbox_min_max(task.model_ids[task.target_index], "ycb")
    axis = pose[:3, 2]  # the cup pushes along +z_model, into the base
    roll = np.array([0.0, 0.0, -1.0]) - axis[2] * axis
    roll /= np.linalg.norm(roll)
    tcp = np.eye(4)
    tcp[:3, :3] = np.stack([roll, np.cross(axis, roll), axis], 1)
    tcp[:3, 3] = pose[:3, :3] @ np.array([0.0, 0.0, lo[2]]) + pose[:3, 3]
    return tcp


def grasp_estimated(planner, model_id: str, seed: int) -> tuple[np.ndarray, str]:
    """Grasp the box as the method does: estimate its pose from the top camera (ICP and colour), grasp it
    with the grasp primitive, then look again when the estimate is in doubt, else check it after the lift
    (``settle_estimate``). Returns the
    grasp in the estimated object frame and how up or down was decided."""
    task = planner.base_env
    frame = CameraFrame.from_observation(task.get_obs())
    estimate = estimate_target_pose(PoseEstimationConfig(), frame, seg_id(task.target), model_id, "ycb")
    assert estimate.ok, estimate.reason
    outcome = grasp(planner, frame=frame, target_id=seg_id(task.target), target_index=0, config=GraspConfig(),
                    rng=np.random.default_rng(seed), object_pose=estimate.matrix)
    assert outcome.ok, outcome
    outcome, appearance = settle_estimate(planner, outcome, estimate, target_id=seg_id(task.target), asset_set="ycb", pose_config=PoseEstimationConfig(),
                                          config=SecondLookConfig())
    return outcome.tcp_in_object, appearance


@pytest.mark.render
@pytest.mark.slow
@pytest.mark.parametrize("model_id", CLASSES)
def test_a_face_down_box_is_placed_upright_from_its_pose_estimate_in_each_pose(env, config, model_id):
    """Every pose with the box's top not up (4 sides, and on its top), the grasp from the pose estimate:
    the two-tone print must tell its top from its bottom, which its geometry cannot, and the grasp is the
    grasp primitive's."""
    outcomes = []
    for seed, (name, lying) in enumerate(FACE_DOWN.items()):
        planner = reset_lone_box(env, model_id, lying, seed)
        tcp_in_object, appearance = grasp_estimated(planner, model_id, seed)
        outcome = place(planner, config=config, tcp_in_object=tcp_in_object, settle=settle_table(model_id, "ycb", config.intermediate_clearance_m))
        outcomes.append((name, appearance, outcome.status, outcome.used_intermediate, round(outcome.goal_distance_m, 4), round(outcome.goal_angle_deg, 1), outcome.reason))
    print(model_id, outcomes)
    assert all(status == "ok" for _, _, status, *_ in outcomes), outcomes
    assert all(distance <= 0.02 and angle <= 15 for *_, distance, angle, _ in outcomes)


@pytest.mark.render
@pytest.mark.slow
def test_box_held_by_its_base_is_placed_through_an_intermediate_release(env, config):
    """Held by its base (cup horizontal), with ReorientBot's ideal suction weld: this test is about the
    choice of release and the regrasp. No direct place exists (the cup would point up at the goal), so
    every success went through a release and a regrasp, 5 of 5."""
    model_id = "003_cracker_box"
    outcomes = []
    for seed in SEEDS:
        planner = reset_lone_box(env, model_id, ON_NARROW_FACE, seed, max_yaw=0.4)
        env.unwrapped.agent.configure_suction(SuctionConfig(ideal=True))
        tcp_in_object = grasp_oracle(planner, base_face_tcp(env.unwrapped))
        outcomes.append(place(planner, config=config, tcp_in_object=tcp_in_object, settle=settle_table(model_id, "ycb", config.intermediate_clearance_m)))
    env.unwrapped.agent.configure_suction(SuctionConfig())
    print(model_id, "base grasp", [(o.status, o.tries, round(o.sim_time_s, 1), round(o.goal_distance_m, 4), round(o.goal_angle_deg, 1), o.reason) for o in outcomes])
    successes = [o for o in outcomes if o.status == "ok"]
    assert len(successes) == 5, outcomes
    assert all(o.used_intermediate and o.tries >= 1 for o in successes)
    assert all(o.goal_distance_m <= 0.02 and o.goal_angle_deg <= 15 for o in successes)
    assert all(o.status in PLACE_STATUSES for o in outcomes)


@pytest.mark.render
@pytest.mark.slow
def test_a_grasp_made_without_an_estimate_is_placed_from_the_estimate_in_the_cup(env, config):
    """The grasp-time estimate failed (here: none made), the grasp held: the estimate in the cup gives the
    grasp in the object's frame within 1 cm and 5 deg of the truth, and the box is placed from it."""
    model_id = "004_sugar_box"
    planner = reset_lone_box(env, model_id, FACE_DOWN["big face, top to +x"], seed=3)
    task = env.unwrapped
    frame = CameraFrame.from_observation(task.get_obs())
    outcome = grasp(planner, frame=frame, target_id=seg_id(task.target), target_index=0, config=GraspConfig(), rng=np.random.default_rng(3))
    assert outcome.ok and outcome.tcp_in_object is None, outcome
    outcome, appearance = estimate_in_cup(planner, outcome, target_id=seg_id(task.target), asset_set="ycb", pose_config=PoseEstimationConfig(),
                                          config=SecondLookConfig())
    error = np.linalg.inv(true_tcp_in_object(task)) @ outcome.tcp_in_object
    assert appearance != "failed_in_cup" and np.linalg.norm(error[:3, 3]) < 0.01, (appearance, error)
    assert np.degrees(Rotation.from_matrix(error[:3, :3]).magnitude()) < 5
    placed = place(planner, config=config, tcp_in_object=outcome.tcp_in_object, settle=settle_table(model_id, "ycb", config.intermediate_clearance_m))
    assert placed.status == "ok", placed


@pytest.mark.render
@pytest.mark.slow
def test_a_box_stood_up_by_a_side_grasp_stays_at_its_goal_for_every_goal_yaw(env, config):
    """A cracker box lying on its big face, suctioned on it from above, is stood upright with the cup
    horizontal at half its height. For goal yaws a quarter turn apart, the cup would point back at the
    robot for some: the place must choose the turn that leaves the arm room to back off, lift clear and go
    home without sweeping the box over (before: on validation pile 300209 the arm, folded at a joint limit,
    knocked such a box 0.24 m off its goal, 90 deg over). 4 of 4 placed, and still there after the arm left."""
    model_id = "003_cracker_box"
    outcomes = []
    for seed, goal_yaw in enumerate(np.deg2rad([0.0, 90.0, 180.0, -90.0])):
        planner = reset_lone_box(env, model_id, ON_BIG_FACE, seed, goal_yaw=float(goal_yaw))
        tcp_in_object = grasp_oracle(planner, top_face_tcp(env.unwrapped, target_pose(env.unwrapped)))
        outcome = place(planner, config=config, tcp_in_object=tcp_in_object, settle=settle_table(model_id, "ycb", config.intermediate_clearance_m))
        outcomes.append((round(float(np.rad2deg(goal_yaw))), outcome.status, outcome.used_intermediate, round(outcome.goal_distance_m, 4), round(outcome.goal_angle_deg, 1), outcome.reason))
    print(model_id, "side grasp", outcomes)
    assert all(status == "ok" and not intermediate for _, status, intermediate, *_ in outcomes), outcomes


@pytest.mark.render
@pytest.mark.slow
def test_a_box_that_reaches_the_table_early_is_let_go_there_not_pressed_out_of_the_cup(env, config):
    """An estimate that puts the standing sugar box 2 cm higher than it is (the cup 2 cm nearer its centre):
    the box meets the table 1.5 cm before the descent's end. Pressed on, the hold slipped past 1 cm and the
    box counted as dropped; the descent stops where the box touches the table, and it is released there,
    standing at the goal."""
    model_id = "004_sugar_box"
    planner = reset_lone_box(env, model_id, Rotation.identity(), seed=2)
    task = env.unwrapped
    sealed = suction(planner, top_face_tcp(task, target_pose(task)))
    assert sealed is not None, "test grasp failed"
    believed = target_pose(task)
    believed[2, 3] += 0.02
    outcome = place(planner, config=config, tcp_in_object=np.linalg.inv(believed) @ sim_pose_matrix(task.agent.tcp.pose),
                    settle=settle_table(model_id, "ycb", config.intermediate_clearance_m))
    assert outcome.status == "ok" and not outcome.used_intermediate, outcome


PITCHER_BESIDE_GOAL = ([0.2738, -0.4102, 0.0553], [-0.4853, -0.6479, -0.2236, -0.5429])
"""Validation pile 300578's pitcher, lying 15 cm from the goal pad's centre with its side reaching over the pad's
edge, when the cracker box was let down at the goal: position (m), wxyz."""


@pytest.mark.render
@pytest.mark.slow
def test_a_box_let_down_against_a_neighbour_at_the_goal_is_lifted_back_not_released_tilted(env, config):
    """The held cracker box, stood up by a side grasp, meets pile 300578's lying pitcher on its way down at the
    goal (its collision box, shrunk 1 cm per side, clears the pitcher's cloud). Released there, it leant 10 deg
    against the pitcher and, in the pile, fell over (0.19 m / 91 deg off); here it was left leaning 11 deg.
    Now the descent stops at the first touch that is not the table, the cup lifts the box back and the place
    goes on: the release is blocked by the pitcher at least once, and the box ends placed, standing within
    6 deg of upright (2.4 deg)."""
    import aer.skills.place_motions as place_motions

    planner = reset_lone_box(env, "003_cracker_box", ON_BIG_FACE, seed=0)
    task = env.unwrapped
    scene = {
        "format": "ae-reorient-scene", "version": 1, "asset_set": "ycb", "seed": None, "target_index": 0,
        "objects": [{"model_id": "003_cracker_box", "pose": [*target_pose(task)[:3, 3], *rotation_to_quat(target_pose(task)[:3, :3])]},
                    {"model_id": "019_pitcher_base", "pose": [0.40, 0.25, 0.0553, *PITCHER_BESIDE_GOAL[1]]}],
        "goal": {"xy": list(layout.GOAL_PAD_XY), "yaw": 0.0},
    }
    env.reset(options={"scene": scene})  # scenes keep objects in the workspace: the pitcher is moved beside the goal after
    task.objects[1].set_pose(sapien.Pose(*PITCHER_BESIDE_GOAL))
    from aer.skills.motion import SuctionArm

    planner = SuctionArm(env)
    planner.hold(10)
    tcp_in_object = grasp_oracle(planner, top_face_tcp(task, target_pose(task)))
    releases = []
    original = place_motions.execute_release

    def recorded(*args, **kwargs):
        releases.append(original(*args, **kwargs))
        return releases[-1]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("aer.skills.place.execute_release", recorded)
        outcome = place(planner, config=config, tcp_in_object=tcp_in_object, settle=settle_table("003_cracker_box", "ycb", config.intermediate_clearance_m))
    goal_up_in_model = quat_to_rotation(task.goal_pose()[1]).T[:, 2]
    tilt_deg = float(np.degrees(np.arccos(np.clip((target_pose(task)[:3, :3] @ goal_up_in_model)[2], -1.0, 1.0))))
    print("releases", releases, outcome, "tilt", tilt_deg)
    assert ("blocked", "the held object met 019_pitcher_base (obj_01) on its way down") in releases
    assert outcome.status == "ok" and tilt_deg < 6.0, (outcome, tilt_deg)


PITCHER_RELEASED = ([0.30313471, -0.55248535, 0.12188723], [-0.9927032, -3.14e-05, -5.49e-06, 0.12058385])
"""Validation pile 300249's pitcher where the cup let it go, standing at its goal: position (m), wxyz."""
ARM_AT_RELEASE = np.array([1.18223739, -1.6883049, -1.95453584, -0.9052608, 0.0898525, 1.37104142, -0.86978555])
"""The arm's joints there (rad): a side grasp, joint 2 75 mrad from its limit."""


def reset_after_release(env, model_id: str, released: tuple, arm_qpos: np.ndarray):
    """Reset to a lone ``model_id`` at a pile's release state: the object at ``released`` (position (m),
    wxyz) on the goal pad, the arm at ``arm_qpos`` (7,) rad, at rest; returns (task, planner)."""
    from aer.skills.motion import SuctionArm

    scene = {
        "format": "ae-reorient-scene", "version": 1, "asset_set": "ycb", "seed": None,
        "objects": [{"model_id": model_id, "pose": [0.45, 0.0, released[0][2], *released[1]]}],
        "target_index": 0, "goal": {"xy": [0.30, -0.56], "yaw": 0.0},
    }
    env.reset(options={"scene": scene})  # a scene file keeps objects in the pile's workspace: moved to the goal pad next
    task, planner = env.unwrapped, SuctionArm(env)
    task.target.set_pose(sapien.Pose(*released))
    task.agent.robot.set_qpos(arm_qpos)
    task.agent.robot.set_qvel(np.zeros(7))
    planner.hold(5)
    return task, planner


@pytest.mark.render
@pytest.mark.slow
def test_a_cup_that_cannot_back_off_its_full_length_backs_off_less_and_leaves_a_standing_pitcher_standing(env, config):
    """From validation pile 300249's release (the pitcher standing at its goal, the cup on its side, the arm
    near a joint limit) no straight back-off of ``retreat_m`` has a plan. The cup was then lifted straight
    up along the pitcher's side and tipped it over (87 deg off its goal); it now backs off a shorter way
    first: the pitcher stays standing where it was, and the cup ends clear above it."""
    task, planner = reset_after_release(env, "019_pitcher_base", PITCHER_RELEASED, ARM_AT_RELEASE)
    assert task.agent.is_contacting(task.target), "the cup should touch the pitcher's side, as at the release"
    before, cup_before = target_pose(task), tcp_pose(task)
    assert planner.plan_straight(pose_world=np.concatenate([cup_before[:3, 3] - config.retreat_m * cup_before[:3, 2],
                                                            rotation_to_quat(cup_before[:3, :3])])).status != "ok"
    retreat(planner, config, PlaceTally(tcp_in_object=np.eye(4), released_at=before))
    planner.hold(20)
    after = target_pose(task)
    assert np.degrees(np.arccos(np.clip(after[2, 2], -1.0, 1.0))) < 3.0, after  # still standing
    assert np.linalg.norm(after[:3, 3] - before[:3, 3]) < 0.01
    assert tcp_pose(task)[2, 3] > before[2, 3] + config.lift_m and not task.agent.is_contacting(task.target)


BLEACH_PLACED = ([0.29419, -0.55308, 0.12581], [-0.99998, 0.00028, 0.00035, -0.0063])
"""Validation pile 300262's bleach bottle standing at its goal after the release: position (m), wxyz."""
ARM_BESIDE_BLEACH = np.array([2.70656, -1.6967, 2.07014, -0.49312, -0.05603, 0.98104, -0.13049])
"""The arm's joints there after the retreat (rad): the cup beside the bottle, the wrist at a joint limit."""


@pytest.mark.render
@pytest.mark.slow
def test_an_arm_with_no_clear_way_home_stays_beside_a_placed_target_instead_of_sweeping_it(env, config):
    """From validation pile 300262's state after the retreat, no path home clear of the bottle exists; the
    path that ignored obstacles swept it off the table (1.6 m from its goal). With the target placed
    (``may_disturb=False``) the arm stays: the bottle stands where it was placed."""
    task, planner = reset_after_release(env, "021_bleach_cleanser", BLEACH_PLACED, ARM_BESIDE_BLEACH)
    before, joints_before = target_pose(task), planner.current_qpos()
    return_to_observe(planner, PlaceTally(tcp_in_object=np.eye(4), released_at=before), may_disturb=False)
    planner.hold(20)
    after = target_pose(task)
    assert np.degrees(np.arccos(np.clip(after[2, 2], -1.0, 1.0))) < 3.0, after  # still standing
    assert np.linalg.norm(after[:3, 3] - before[:3, 3]) < 0.01
    assert np.abs(planner.current_qpos() - joints_before).max() < 0.02


@pytest.mark.render
@pytest.mark.slow
def test_a_held_box_left_low_by_a_short_lift_is_raised_clear_of_the_table_before_it_is_carried(env, config):
    """A grasp whose straight lift fell short leaves the object just above the table (validation pile 300205:
    a bleach bottle 4 cm up, then knocked out of the cup by a carrying path that skimmed the table). Held
    2 cm above the table, a sugar box is raised until its lowest point is ``carry_clearance_m`` up, and one
    already that high is not moved."""
    from aer.skills.settle import lowest_z

    planner = reset_lone_box(env, "004_sugar_box", ON_BIG_FACE, seed=3)
    task = env.unwrapped
    tcp_in_object = grasp_oracle(planner, top_face_tcp(task, target_pose(task)))
    lo, hi = bbox_min_max("004_sugar_box", "ycb")
    lowest = lambda: target_pose(task)[2, 3] + lowest_z(target_pose(task)[:3, :3], lo, hi)  # noqa: E731
    down = tcp_pose(task)
    down[2, 3] -= lowest() - 0.02
    planner.execute(planner.plan_straight(pose_world=np.concatenate([down[:3, 3], rotation_to_quat(down[:3, :3])])))
    assert lowest() == pytest.approx(0.02, abs=0.005)
    lift_clear(planner, config, PlaceTally(tcp_in_object=tcp_in_object))
    assert task.agent.attached() is task.target and lowest() == pytest.approx(config.carry_clearance_m, abs=0.005)
    tally = PlaceTally(tcp_in_object=tcp_in_object)
    lift_clear(planner, config, tally)
    assert tally.sim_time_s == 0.0


@pytest.mark.render
@pytest.mark.slow
def test_the_place_ik_check_holds_the_target_box_and_leaves_the_planner_as_it_was(env, config):
    """``ik_ok`` checks a TCP pose with the held target's box attached (validation pile 300217: every cup
    turn of a regrasp passed the check without it, and no goal place had IK with it). A sugar box held by
    its top face, moved 15 cm over open table: the TCP where the box would be 2 cm into the table (its 1 cm
    shrunk box then overlaps the table's voxels) fails, 5 cm above its resting height passes, the bare arm
    reaches both, and the planner carries what it carried before."""
    from aer.skills.place_motions import ik_ok, set_scene_obstacles

    planner = reset_lone_box(env, "004_sugar_box", ON_BIG_FACE, seed=2)
    task = env.unwrapped
    tcp_in_object = np.linalg.inv(target_pose(task)) @ top_face_tcp(task, target_pose(task))
    set_scene_obstacles(planner)
    tally = PlaceTally(tcp_in_object=tcp_in_object)
    resting = target_pose(task) @ tcp_in_object
    resting[1, 3] += 0.15  # over table the camera sees (the box hides the table under it)
    into_table, above = resting.copy(), resting.copy()
    into_table[2, 3] -= 0.02
    above[2, 3] += 0.05
    assert not ik_ok(planner, into_table, tcp_in_object, tally)
    assert ik_ok(planner, above, tcp_in_object, tally)
    assert planner.carried_box is None and tally.planning_time_s > 0
    assert planner.reachable(pose_world=np.concatenate([into_table[:3, 3], rotation_to_quat(into_table[:3, :3])]))


@pytest.mark.render
@pytest.mark.slow
def test_a_grasp_tries_the_cup_turn_that_what_follows_can_use_first(env):
    """``grasp(prefer_grasp=...)``: with only the cup turned half a turn from its first turn accepted (a test
    on the grasp in the object's frame), the grasp of a lying cracker box seals with the cup turned that way."""
    planner = reset_lone_box(env, "003_cracker_box", ON_BIG_FACE, seed=4, max_yaw=0.3)
    task = env.unwrapped
    frame = CameraFrame.from_observation(task.get_obs())
    kwargs = dict(frame=frame, target_id=seg_id(task.target), target_index=0, config=GraspConfig(), rng=np.random.default_rng(0),
                  object_pose=target_pose(task))
    first = grasp(planner, **kwargs)
    assert first.ok, first
    first_x = first.tcp_in_object[:3, 0]  # the cup's x axis in the box's frame
    planner = reset_lone_box(env, "003_cracker_box", ON_BIG_FACE, seed=4, max_yaw=0.3)
    asked = []
    turned = grasp(planner, **kwargs, prefer_grasp=lambda grasp_in_object: asked.append(grasp_in_object) or float(grasp_in_object[:3, 0] @ first_x) < -0.9)
    assert turned.ok, turned
    assert len(asked) >= 4 and float(turned.tcp_in_object[:3, 0] @ first_x) < -0.9


@pytest.mark.render
@pytest.mark.slow
def test_ideal_weld_keeps_a_box_held_by_its_base_rigid_in_the_cup(env):
    """Held by its base (cup horizontal, the box's weight as a lever on the cup), the ideal weld keeps the
    grasp: the box turns under 0.2 deg and moves under 1 mm in the cup over a 1 s hold and a 20 cm lift."""
    planner = reset_lone_box(env, "003_cracker_box", ON_NARROW_FACE, seed=1, max_yaw=0.4)
    task = env.unwrapped
    task.agent.configure_suction(SuctionConfig(ideal=True))
    try:
        before = grasp_oracle(planner, base_face_tcp(task))
        planner.hold(20)
        up = sim_pose_matrix(task.agent.tcp.pose)
        up[2, 3] += 0.20
        lift = planner.plan_straight(pose_world=np.concatenate([up[:3, 3], rotation_to_quat(up[:3, :3])]))
        assert lift.ok, lift.reason
        planner.execute(lift)
        after = true_tcp_in_object(task)
    finally:
        task.agent.release()
        task.agent.configure_suction(SuctionConfig())
    turned = np.degrees(Rotation.from_matrix(before[:3, :3].T @ after[:3, :3]).magnitude())
    assert turned < 0.2 and np.linalg.norm(after[:3, 3] - before[:3, 3]) < 0.001


@pytest.mark.render
@pytest.mark.slow
def test_unreachable_goal_returns_a_failure_outcome_with_its_reason(env, config):
    model_id = "004_sugar_box"
    planner = reset_lone_box(env, model_id, ON_BIG_FACE, seed=0, goal_xy=(1.5, 0.0))
    tcp_in_object = grasp_oracle(planner, top_face_tcp(env.unwrapped, target_pose(env.unwrapped)))
    outcome = place(planner, config=config, tcp_in_object=tcp_in_object, settle=settle_table(model_id, "ycb", config.intermediate_clearance_m))
    assert outcome.status == "goal_unreachable" and outcome.reason
    assert not outcome.used_intermediate and outcome.goal_distance_m > 1.0


@pytest.mark.render
@pytest.mark.slow
def test_a_goal_another_object_lies_on_is_reported_occupied_not_unreachable(env, config):
    """A cracker box lying on the goal pad (validation pile 300214: a grasp knocked a block there): placing a
    held sugar box ends 'goal_occupied', naming the voxels, without an intermediate release, which no grasp
    could help; the free goal of the same scene without the cracker box counts none."""
    from aer.skills.place import goal_blockers
    from aer.skills.place_motions import set_scene_obstacles

    planner = reset_lone_box(env, "004_sugar_box", ON_BIG_FACE, seed=0)
    task = env.unwrapped
    set_scene_obstacles(planner)
    assert goal_blockers(planner) == 0
    scene = {
        "format": "ae-reorient-scene", "version": 1, "asset_set": "ycb", "seed": None, "target_index": 0,
        "objects": [{"model_id": "004_sugar_box", "pose": [*target_pose(task)[:3, 3], *rotation_to_quat(target_pose(task)[:3, :3])]},
                    {"model_id": "003_cracker_box", "pose": [0.40, 0.25, 0.035, *ON_BIG_FACE.as_quat(scalar_first=True)]}],
        "goal": {"xy": list(layout.GOAL_PAD_XY), "yaw": 0.0},
    }
    env.reset(options={"scene": scene})  # scenes keep objects in the workspace: the box is moved to the pad after
    task.objects[1].set_pose(sapien.Pose(p=[*layout.GOAL_PAD_XY, 0.035], q=ON_BIG_FACE.as_quat(scalar_first=True)))
    from aer.skills.motion import SuctionArm

    planner = SuctionArm(env)
    planner.hold(10)
    tcp_in_object = grasp_oracle(planner, top_face_tcp(task, target_pose(task)))
    outcome = place(planner, config=config, tcp_in_object=tcp_in_object, settle=settle_table("004_sugar_box", "ycb", config.intermediate_clearance_m))
    assert outcome.status == "goal_occupied" and "voxels" in outcome.reason
    assert not outcome.used_intermediate and outcome.tries == 0


def test_place_config_rejects_out_of_range_values():
    with pytest.raises(ConfigError):
        PlaceConfig(goal_yaw_offsets_deg=(20.0,))
    with pytest.raises(ConfigError):
        PlaceConfig(approach_m=0.0)


def test_free_spots_are_searched_on_the_table_away_from_clutter_and_goal():
    """A pile at the pile centre and one box elsewhere: every spot returned is clear of both by the free
    radius, within reach, away from the goal, spaced out; nearest the goal first; a crowded table has none."""
    from aer.skills.place_intermediate import free_spots_in

    config = PlaceConfig()
    rng = np.random.default_rng(0)
    pile = np.column_stack([rng.uniform(0.30, 0.60, 3000), rng.uniform(-0.15, 0.15, 3000), rng.uniform(0.0, 0.15, 3000)])
    box = np.column_stack([rng.uniform(0.28, 0.36, 300), rng.uniform(0.35, 0.45, 300), np.full(300, 0.05)])
    goal = np.array(layout.GOAL_PAD_XY)
    radius = config.spot_radius_m("003_cracker_box", "ycb")
    spots = np.array(free_spots_in(np.concatenate([pile, box]), goal, config, radius))
    assert 1 <= len(spots) <= config.max_spots
    for cloud in (pile, box):
        assert np.min(np.linalg.norm(spots[:, None] - cloud[None, :, :2], axis=2)) >= radius
    reach, to_goal = np.linalg.norm(spots, axis=1), np.linalg.norm(spots - goal, axis=1)
    assert np.all((reach >= config.spot_reach_m[0]) & (reach <= config.spot_reach_m[1])) and np.all(to_goal >= config.goal_clearance_m)
    assert np.all(np.diff(to_goal) >= -1e-9)
    assert min(np.linalg.norm(a - b) for i, a in enumerate(spots) for b in spots[i + 1 :]) >= config.spot_spacing_m
    everywhere = np.column_stack([rng.uniform(-0.2, 1.1, 20000), rng.uniform(-0.6, 0.6, 20000), np.full(20000, 0.05)])
    assert free_spots_in(everywhere, goal, config, radius) == []


SIDE_HELD_SUGAR_BOX = np.array([  # validation pile 300277's grasp: the cup on the big -x face, 2.4 cm off its centre
    [-0.008, 0.079, 0.997, -0.022],
    [0.239, 0.968, -0.075, 0.024],
    [-0.971, 0.237, -0.026, -0.051],
    [0.0, 0.0, 0.0, 1.0],
])
"""(4, 4) TCP pose in the sugar box's model frame (rounded to the mm)."""


@pytest.mark.render
@pytest.mark.slow
def test_a_box_held_by_its_side_is_released_higher_when_no_low_release_has_ik(env, config):
    """Validation piles 300220 and 300277: a sugar box held by its big side face cannot stand at the goal
    (the hand would be below the cup, at the table), and every release 1 cm above the table puts the hand
    there too: no IK with the table in the obstacles. Released from the next height instead, it is
    regrasped and placed; with no higher height allowed, the same grasp ends 'no_intermediate'."""
    rotation, _ = Rotation.align_vectors(SIDE_HELD_SUGAR_BOX[:3, :3].T, np.eye(3))  # the nearest rotation to the rounded one
    grasp_in_box = SIDE_HELD_SUGAR_BOX.copy()
    grasp_in_box[:3, :3] = rotation.as_matrix()
    settle = settle_table("004_sugar_box", "ycb", config.intermediate_clearance_m)
    outcomes = {}
    for name, place_config in (("low only", PlaceConfig(higher_release_clearances_m=())), ("default", config)):
        planner = reset_lone_box(env, "004_sugar_box", ON_BIG_FACE, seed=1, max_yaw=0.3)
        tcp_in_object = grasp_oracle(planner, target_pose(env.unwrapped) @ grasp_in_box)
        outcomes[name] = place(planner, config=place_config, tcp_in_object=tcp_in_object, settle=settle)
    print({name: (o.status, o.used_intermediate, round(o.goal_distance_m, 4), round(o.goal_angle_deg, 1), o.reason) for name, o in outcomes.items()})
    assert outcomes["low only"].status == "no_intermediate" and "none passed IK" in outcomes["low only"].reason, outcomes["low only"]
    placed = outcomes["default"]
    assert placed.status == "ok" and placed.used_intermediate, placed
    assert placed.goal_distance_m <= 0.02 and placed.goal_angle_deg <= 15
