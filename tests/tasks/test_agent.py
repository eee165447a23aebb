"""The suction Panda agent (aer_tasks.agent) on the real simulator.

A test-only env puts the robot base at the world origin on a table whose top is z = 0, one YCB cracker box
lying flat at the workspace centre (0.5, 0), and a 640x480 top-down camera at (0.5, 0, 1.0). The arm is
moved by mplib IK and ``pd_joint_pos`` targets interpolated in joint space.
"""

import gymnasium as gym
import mplib
import numpy as np
import pytest
import sapien
from mani_skill.agents.registration import REGISTERED_AGENTS
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.building import actors
from mani_skill.utils.building.actors.ycb import get_ycb_builder
from mani_skill.utils.registration import register_env

from aer_tasks.agent import PandaSuction, SuctionConfig, resolved_srdf_path
from aer_tasks.system_checks import PreflightError, ensure_assets

ENV_ID = "AerTestPandaSuction-v0"
WORKSPACE_CENTRE = np.array([0.5, 0.0])
BOX_HALF_HEIGHT = 0.0359
"""Half of the cracker box's smallest side (m): lying flat, its centre height above the table."""
BOX_TOP_Z = 2 * BOX_HALF_HEIGHT
CUP_DOWN = np.array([0.0, 1.0, 0.0, 0.0])
"""wxyz quaternion turning the TCP's +z (the cup axis) to world -z."""


@register_env(ENV_ID, max_episode_steps=100_000)
class SuctionTestEnv(BaseEnv):
    """Table (top at z = 0), robot base at the origin, one cracker box lying flat at (0.5, 0)."""

    SUPPORTED_ROBOTS = ["panda_suction"]
    agent: PandaSuction

    def __init__(self, *args, robot_uids="panda_suction", **kwargs):
        super().__init__(*args, robot_uids=robot_uids, **kwargs)

    @property
    def _default_sensor_configs(self):
        pose = sapien_utils.look_at(eye=[0.5, 0.0, 1.0], target=[0.5, 0.0, 0.0], up=[1, 0, 0])
        return [CameraConfig("top", pose=pose, width=640, height=480, fov=np.deg2rad(50), near=0.01, far=2.0)]

    def _load_agent(self, options: dict):
        super()._load_agent(options, sapien.Pose())

    def _load_scene(self, options: dict):
        actors.build_box(
            self.scene, half_sizes=[0.7, 0.7, 0.05], color=[0.8, 0.7, 0.5, 1], name="table",
            body_type="static", initial_pose=sapien.Pose(p=[0.4, 0.0, -0.05]),
        )
        builder = get_ycb_builder(self.scene, "003_cracker_box")
        builder.initial_pose = sapien.Pose(p=[0.5, 0.0, 0.5])
        self.box = builder.build(name="cracker_box")

    def _initialize_episode(self, env_idx, options: dict):
        qpos = self.agent.keyframes["rest"].qpos
        self.agent.robot.set_pose(sapien.Pose())
        self.agent.robot.set_qpos(qpos)
        # Box x axis (its smallest side) turned to world z: largest face up.
        flat = sapien.Pose(p=[*WORKSPACE_CENTRE, BOX_HALF_HEIGHT], q=[np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])
        self.box.set_pose(flat)


@pytest.fixture(scope="module")
def ycb_assets():
    """The YCB set found as the scripts find it (``aer_tasks.system_checks``); a skip that names the fix if absent."""
    try:
        return ensure_assets(("003_cracker_box",), allow_download=False)
    except PreflightError as err:
        pytest.skip(f"needs the YCB cracker box: {err}")


@pytest.fixture(scope="module")
def env(ycb_assets):
    env = gym.make(ENV_ID, obs_mode="none", control_mode="pd_joint_pos", sim_backend="cpu", reward_mode="none")
    yield env.unwrapped
    env.close()


@pytest.fixture(scope="module")
def planner():
    return mplib.Planner(urdf=PandaSuction.urdf_path, srdf=str(resolved_srdf_path()), move_group="suction_tip")


@pytest.fixture
def scene(env):
    """The env reset, the box settled on the table, default suction config."""
    env.reset(seed=0)
    env.agent.configure_suction(SuctionConfig())
    hold(env, env.agent.robot.get_qpos()[0].numpy(), seconds=0.3)
    return env


def ik(planner, tcp_pose: sapien.Pose, seed_qpos: np.ndarray) -> np.ndarray:
    """Arm qpos (7,) rad putting the TCP at ``tcp_pose`` (world = robot base frame)."""
    status, result = planner.IK(np.concatenate([tcp_pose.p, tcp_pose.q]), seed_qpos)
    assert status == "Success", status
    return result[0][:7]


def hold(env, qpos: np.ndarray, seconds: float) -> None:
    """Step the env with a constant ``pd_joint_pos`` target for ``seconds`` of sim time."""
    for _ in range(round(seconds * env.control_freq)):
        env.step(qpos)


def move(env, qpos: np.ndarray, seconds: float) -> None:
    """Interpolate ``pd_joint_pos`` targets linearly from the current qpos to ``qpos`` over ``seconds``."""
    start = env.agent.robot.get_qpos()[0].numpy()
    steps = round(seconds * env.control_freq)
    for k in range(1, steps + 1):
        env.step(start + (qpos - start) * k / steps)


def teleport(env, qpos: np.ndarray) -> None:
    """Set the arm to ``qpos`` with zero velocity and matching drive targets, then step once for contacts."""
    env.agent.robot.set_qpos(qpos)
    env.agent.robot.set_qvel(np.zeros(7))
    env.step(qpos)


def touch_top(env, planner, tilt_deg: float = 0.0) -> np.ndarray:
    """Put the cup on the box's top face, its axis ``tilt_deg`` off the face normal; return the arm qpos.

    Tilted, the cup's lowest rim point (radius 20 mm) touches the face 1 mm above the centre of the face.
    """
    tilt = np.deg2rad(tilt_deg)
    gap = 0.02 * np.sin(tilt) + 0.001
    down = sapien.Pose(q=CUP_DOWN)
    tilted = sapien.Pose(q=[np.cos(tilt / 2), np.sin(tilt / 2), 0, 0]) * down  # tilt about world x
    top = env.box.pose.sp.p[2] + BOX_HALF_HEIGHT
    pose = sapien.Pose(p=[*WORKSPACE_CENTRE, top + gap], q=tilted.q)
    qpos = ik(planner, pose, env.agent.keyframes["rest"].qpos)
    teleport(env, qpos)
    return qpos


def lift(env, planner, height_m: float, seconds: float = 1.0, settle_s: float = 0.5) -> np.ndarray:
    """Raise the TCP by ``height_m`` keeping its orientation, then let the arm's PD settle; return the qpos."""
    tcp = env.agent.tcp.pose.sp
    qpos = ik(planner, sapien.Pose(p=tcp.p + [0, 0, height_m], q=tcp.q), env.agent.robot.get_qpos()[0].numpy())
    move(env, qpos, seconds)
    hold(env, qpos, settle_s)
    return qpos


def box_z(env) -> float:
    return float(env.box.pose.sp.p[2])


def test_registered_id_is_this_class():
    assert REGISTERED_AGENTS["panda_suction"].agent_cls is PandaSuction


def test_planner_finds_vertical_cup_pose(planner):
    qpos = ik(planner, sapien.Pose(p=[0.5, 0.0, 0.10], q=CUP_DOWN), PandaSuction.keyframes["rest"].qpos)
    planner.robot.set_qpos(qpos, True)
    tip = planner.robot.get_pinocchio_model().get_link_pose(planner.link_name_2_idx["suction_tip"])
    np.testing.assert_allclose(tip[:3], [0.5, 0.0, 0.10], atol=1e-3)
    assert abs(abs(tip[3:] @ CUP_DOWN) - 1.0) < 1e-4


@pytest.mark.parametrize("keyframe", ["rest", "observe"])
def test_keyframes_are_free_of_self_collision(planner, keyframe):
    assert planner.check_for_self_collision(planner.robot, PandaSuction.keyframes[keyframe].qpos) == []


@pytest.mark.render
@pytest.mark.slow
@pytest.mark.parametrize("mode", ["pd_joint_delta_pos", "pd_ee_delta_pose"])
def test_delta_controllers_hold_still_on_zero_action(ycb_assets, mode):
    env = gym.make(ENV_ID, obs_mode="none", control_mode=mode, sim_backend="cpu", reward_mode="none").unwrapped
    try:
        env.reset(seed=0)
        start = env.agent.tcp.pose.sp.p
        for _ in range(10):
            env.step(np.zeros(env.action_space.shape))
        assert np.linalg.norm(env.agent.tcp.pose.sp.p - start) < 0.005
    finally:
        env.close()


@pytest.mark.render
@pytest.mark.slow
def test_lift_hold_release(scene, planner):
    env = scene
    assert abs(box_z(env) - BOX_HALF_HEIGHT) < 0.003
    touch_top(env, planner)
    assert env.agent.is_contacting(env.box)
    assert env.agent.activate() is env.box
    target = lift(env, planner, 0.10)
    lifted_z = box_z(env)
    assert lifted_z - BOX_HALF_HEIGHT == pytest.approx(0.10, abs=0.01)
    heights = []
    for _ in range(3 * env.control_freq):
        env.step(target)
        heights.append(box_z(env))
    assert env.agent.attached() is env.box
    assert np.max(np.abs(np.array(heights) - lifted_z)) < 0.01
    assert env.agent.release() is env.box
    hold(env, target, seconds=1.0)
    assert env.agent.attached() is None
    assert box_z(env) == pytest.approx(BOX_HALF_HEIGHT, abs=0.005)


@pytest.mark.render
@pytest.mark.slow
def test_seal_angle(scene, planner):
    env = scene
    touch_top(env, planner, tilt_deg=60.0)
    assert env.agent.is_contacting(env.box)
    assert env.agent.activate() is None
    touch_top(env, planner, tilt_deg=0.0)
    assert env.agent.activate() is env.box


@pytest.mark.render
@pytest.mark.slow
@pytest.mark.parametrize("ideal", [False, True])
def test_weak_hold_slips_unless_ideal(scene, planner, ideal):
    """A 1 N hold cannot carry the 0.41 kg box: the slip check drops it, the ideal weld does not."""
    env = scene
    env.agent.configure_suction(SuctionConfig(ideal=ideal, hold_force_limit_n=1.0))
    touch_top(env, planner)
    assert env.agent.activate() is env.box
    target = lift(env, planner, 0.10)
    hold(env, target, seconds=1.0)
    if ideal:
        assert env.agent.attached() is env.box
        assert box_z(env) - BOX_HALF_HEIGHT == pytest.approx(0.10, abs=0.01)
    else:
        assert env.agent.attached() is None
        assert box_z(env) == pytest.approx(BOX_HALF_HEIGHT, abs=0.005)
        drop = env.agent.last_drop  # the box never left the table: the 1 N hold let the cup rise without it
        assert 0.01 < drop.slip_m < 0.02 and drop.touching == ("table",)
        assert drop.text() == f"slipped {100 * drop.slip_m:.1f} cm in the cup while touching table"
