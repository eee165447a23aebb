"""Motion for the suction Panda: plan with mplib (through ManiSkill's base solver) and execute in the sim.

- :class:`SuctionArm` is the arm of one env as the skills use it: it plans in joint space (RRTConnect) or
  along straight lines (screw motion), around obstacles from the camera's point cloud when asked, and
  returns a typed :class:`PlanResult` (never a bare -1); :meth:`SuctionArm.execute` runs a plan at the
  control rate and reports the simulated robot time (the paper's time metric: robot motion only); it
  holds the planning world (obstacle cloud, attached box) and the env (``base_env``) the skills act on.
- Frames: the robot base sits at ``aer_tasks.layout.ROBOT_BASE_XYZ`` facing +x; goals are world poses
  ``[x, y, z, qw, qx, qy, qz]``.

Known quirks of mplib 0.1.1 handled here: ``IK()`` takes goals in the base frame and checks collisions with
the flags set before it; ManiSkill's ``PandaStickMotionPlanningSolver`` crashes in its constructor.
"""

from __future__ import annotations

import dataclasses
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import sapien
from mani_skill.examples.motionplanning.base_motionplanner.motionplanner import BaseMotionPlanningSolver

from aer.config import check
from aer.skills.checked_plans import plan_to_roomy_ik, plan_until_clear
from aer.skills.planner_seed import seed_planner_rng
from aer.skills.trajectory import PANDA_JOINT_ACCEL_RAD_S2, PANDA_JOINT_SPEED_RAD_S, at_control_steps, capped_tcp_speed
from aer_tasks.agent import PandaSuction, resolved_srdf_path, resolved_urdf_path
from aer_tasks.layout import ROBOT_BASE_XYZ, table_top_points
from aer_tasks.poses import nearest_quat, quat_multiply, z_turn_quat

_VOXEL_OFFSET = 1 << 20
_VOXEL_MASK = (1 << 21) - 1
CUP_DOWN_WXYZ = np.array([0.0, 1.0, 0.0, 0.0])
"""Orientation of the TCP with the cup axis (+z of ``suction_tip``) pointing straight down."""

@dataclass(frozen=True)
class MotionConfig:
    """Planning and execution settings."""

    joint_speed_limits_rad_s: tuple[float, ...] = PANDA_JOINT_SPEED_RAD_S
    """Joint velocity limits, joints 1-7, rad/s: the Panda's rating."""
    joint_accel_limits_rad_s2: tuple[float, ...] = PANDA_JOINT_ACCEL_RAD_S2
    """Joint acceleration limits, joints 1-7, rad/s^2: the Panda's rating."""
    joint_speed_scale: float = 1.0
    """Fraction of ``joint_speed_limits_rad_s`` used by trajectories."""
    joint_accel_scale: float = 1.0
    """Fraction of ``joint_accel_limits_rad_s2`` used by trajectories."""
    carrying_accel_scale: float = 0.3
    """Further fraction of the acceleration limits for trajectories planned while the cup holds an object
    (the finite suction hold slips under hard accelerations: limit the motion, not the suction). At the full
    rating a drill and a pitcher slipped 1 cm out of the cup while carried
    to their intermediate release, the cup turning at 2.2-3.9 rad/s; at 0.3 neither fell."""
    rrt_time_s: float = 1.0
    """Time budget of one RRTConnect query, wall-clock seconds. A query that needs most of it can fail in a
    starved process (measured: pile 691003 collected at nice 19 beside two busy jobs, 157 s instead of 9, lost
    one approach plan that a process with its fair share of a core found), so a result is reproducible only
    where each process gets a core: do not pause (SIGSTOP) or starve a run that plans."""
    obstacle_voxel_m: float = 0.01
    """Voxel size of the obstacle point cloud, metres."""
    settle_steps: int = 1
    """Control steps held at a trajectory's last waypoint before it counts as done (with the velocity fed
    forward the arm ends a trajectory within about 1 mrad of its last waypoint)."""
    dense_check_rad: float = 0.02
    """Joint step, radians, at which a checked plan (``checked=True``) is tested against the obstacle cloud:
    OMPL validates RRT edges only every ~0.15 rad (1 % of the joint space's extent), about 13 cm at the
    cup, and the time-parameterised spline leaves the validated edges besides; a path beside a box placed
    6 cm thick went through it."""
    checked_tries: int = 4
    """RRT queries a checked plan makes at most before it fails with 'no_clear_path'."""
    ik_joint_margin_rad: float = 0.15
    """A checked plan to a pose ends at an IK solution with every joint this far inside its limits when one
    exists, radians: mplib takes any, and an arm that placed a box upright with joint 2 28 mrad from its
    limit could neither back off nor lift straight, so the way home swept the box over."""

    def __post_init__(self):
        check(0 < self.joint_speed_scale <= 1, "joint_speed_scale", f"must be in (0, 1], got {self.joint_speed_scale}")
        check(0 < self.joint_accel_scale <= 1, "joint_accel_scale", f"must be in (0, 1], got {self.joint_accel_scale}")
        check(0 < self.carrying_accel_scale <= 1, "carrying_accel_scale", f"must be in (0, 1], got {self.carrying_accel_scale}")
        for key in ("joint_speed_limits_rad_s", "joint_accel_limits_rad_s2"):
            limits = getattr(self, key)
            check(len(limits) == 7 and min(limits) > 0, key, f"must be 7 positive limits, got {limits}")
        check(self.rrt_time_s > 0, "rrt_time_s", "must be > 0")
        check(self.obstacle_voxel_m > 0, "obstacle_voxel_m", "must be > 0")
        check(self.settle_steps >= 0, "settle_steps", "must be >= 0")
        check(self.dense_check_rad > 0, "dense_check_rad", f"must be > 0 rad, got {self.dense_check_rad}")
        check(self.checked_tries >= 1, "checked_tries", "must be >= 1")
        check(self.ik_joint_margin_rad >= 0, "ik_joint_margin_rad", f"must be >= 0 rad, got {self.ik_joint_margin_rad}")


@dataclass(frozen=True)
class PlanResult:
    """What a planning query returned."""

    status: str
    """'ok', or the failure: 'no_ik', 'no_path', 'start_in_collision', 'planner_error', 'no_clear_path' (a
    checked plan that kept crossing the obstacles)."""
    reason: str
    """Human-readable detail of a failure ('' when ok)."""
    trajectory: np.ndarray
    """(T, 7) float64 joint positions at the end of each control step, radians; (0, 7) on failure."""
    planning_time_s: float
    """Wall time spent planning, seconds."""
    velocities: np.ndarray | None = None
    """(T, 7) float64 planned joint velocities at the same instants, rad/s (the drives' feed-forward); None: zero."""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass(frozen=True)
class ExecutionResult:
    """What executing a plan took."""

    control_steps: int
    sim_time_s: float
    """Simulated robot time, seconds."""
    stopped: bool = False
    """Whether a ``stop_when`` predicate ended the motion early."""


def make_planner():
    """A bare ``mplib.Planner`` for the suction Panda's arm (TCP ``suction_tip``), e.g. for IK only."""
    import mplib

    return mplib.Planner(urdf=str(resolved_urdf_path()), srdf=str(resolved_srdf_path()), move_group=PandaSuction.tcp_link_name)


def world_to_base(position_world: np.ndarray) -> np.ndarray:
    """(..., 3) world position, metres -> robot base frame, metres."""
    return np.asarray(position_world, dtype=np.float64) - np.asarray(ROBOT_BASE_XYZ)


def cup_down_quat(yaw: float = 0.0) -> np.ndarray:
    """(4,) wxyz orientation of the TCP with the cup pointing down, turned by ``yaw`` about world z."""
    return quat_multiply(z_turn_quat(yaw), CUP_DOWN_WXYZ)


def cup_down_pose(position_world: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """[x, y, z, qw, qx, qy, qz] goal in the base frame: TCP at ``position_world``, cup down, turned by ``yaw``."""
    return np.concatenate([world_to_base(position_world), cup_down_quat(yaw)])


class SuctionArm(BaseMotionPlanningSolver):
    """The suction Panda's arm in one (CPU-sim) ``AERClutter-v1`` env: plans its motions, executes them and
    holds the planning world (a planner, an executor and the world handle the skills reach through).

    ``fast=True`` executes through the task's ``advance`` (no observation rendered per control step);
    ``fast=False`` goes through ``env.step``, so wrappers such as ``RecordEpisode`` see every step.
    ``seed`` seeds the planner's random IK restarts (:func:`seed_planner_rng`): give each episode its own.
    """

    MOVE_GROUP = PandaSuction.tcp_link_name

    def __init__(self, env, config: MotionConfig = MotionConfig(), fast: bool = True, seed: int = 0):
        seed_planner_rng(seed)
        super().__init__(
            env,
            debug=False,
            vis=False,
            base_pose=sapien.Pose(p=list(ROBOT_BASE_XYZ)),
            print_env_info=False,
        )
        self.config, self.fast = config, fast
        self.carried_box: tuple[np.ndarray, np.ndarray] | None = None
        """(3,) size, metres, and (4, 4) pose in the TCP frame of the box carried in collision checks; None: none."""
        self.carried_hull: tuple[np.ndarray, np.ndarray] | None = None
        """The carried object's convex hull, tested against the arm's links in its box's stead: (V, 3)
        vertices in the TCP frame, metres, and (F, 3) int32 faces; None: the box is tested."""
        self._carried_shape = None  # carried_shape()'s geometry, built once per carry_box
        self._obstacle_source = None
        self._set_limits(carrying=False)
        self.on_step = None
        """Optional no-argument callable run after every control step (e.g. a video frame recorder)."""

    # ------------------------------------------------------------- obstacles
    def set_obstacles(self, points_world: np.ndarray | None) -> int:
        """Use these (N, 3) world points (metres) and the table top (``layout.table_top_points``) as obstacles,
        voxelised; None clears them. Returns the count. The same array object as the last call's is not voxelised
        again (branched pushes share their obstacles: ~85 ms a branch); do not modify an array after passing it."""
        if points_world is not None and points_world is self._obstacle_source:
            self.use_point_cloud = True
            return len(self.all_collision_pts)
        self._obstacle_source = points_world
        if points_world is None or len(points_world) == 0:
            self.clear_collisions()
            return 0
        voxel = self.config.obstacle_voxel_m
        points_world = np.concatenate([np.asarray(points_world, np.float64), table_top_points(voxel)])
        cells = np.floor(points_world / voxel).astype(np.int64) + _VOXEL_OFFSET
        keys = np.unique((cells[:, 0] << 42) | (cells[:, 1] << 21) | cells[:, 2])  # 1-D unique: fast
        cells = np.stack([keys >> 42, (keys >> 21) & _VOXEL_MASK, keys & _VOXEL_MASK], 1) - _VOXEL_OFFSET
        cloud = (cells + 0.5) * voxel - np.asarray(ROBOT_BASE_XYZ)
        self.all_collision_pts = cloud
        self.planner.update_point_cloud(cloud)
        self.use_point_cloud = True
        return len(cloud)

    @contextmanager
    def obstacles_left_out(self, leave_out: np.ndarray):
        """Plan inside this block without the obstacle voxels where ``leave_out`` ((N,) bool, aligned with
        :meth:`obstacle_cloud_world`) is True; the whole cloud is back after it, not voxelised again."""
        if not np.any(leave_out):
            yield
            return
        self.planner.update_point_cloud(self.all_collision_pts[~leave_out])
        try:
            yield
        finally:
            self.planner.update_point_cloud(self.all_collision_pts)

    def obstacle_cloud_world(self) -> np.ndarray:
        """(N, 3) centres of the obstacle voxels in use, world metres ((0, 3) when none)."""
        if not self.use_point_cloud or len(self.all_collision_pts) == 0:
            return np.zeros((0, 3))
        return np.asarray(self.all_collision_pts) + np.asarray(ROBOT_BASE_XYZ)

    # ------------------------------------------------------------- planning
    def current_qpos(self) -> np.ndarray:
        return self.robot.get_qpos().cpu().numpy()[0]

    def carry_box(self, size: np.ndarray | None, pose_in_tcp: np.ndarray | None = None, hull_in_tcp: tuple | None = None) -> None:
        """Carry a box of ``size`` (3,) metres at ``pose_in_tcp`` (4, 4) in collision checks; None stops.
        ``hull_in_tcp``: the carried object's convex hull ((V, 3) vertices in the TCP frame, metres; (F, 3)
        faces), tested against the arm's own links instead of the box (:attr:`carried_hull`)."""
        self.carried_box = None if size is None else (np.asarray(size, np.float64), np.asarray(pose_in_tcp, np.float64))
        self.carried_hull = None if size is None or hull_in_tcp is None else hull_in_tcp
        self._carried_shape = None
        if self.carrying:
            rotation, position = pose_in_tcp[:3, :3], pose_in_tcp[:3, 3]
            self.planner.update_attached_box(self.carried_box[0], np.concatenate([position, nearest_quat(rotation)]))

    def carried_shape(self):
        """The carried object as an fcl collision geometry and its (4, 4) pose in the TCP frame: its hull
        (:attr:`carried_hull`) when given, else its box. Built once per :meth:`carry_box` (a 1,812-vertex
        bleach-bottle hull takes 3.5 ms; the dense check tests it at every step of a path)."""
        from mplib.pymp.collision_detection import fcl

        if self._carried_shape is None:
            if self.carried_hull is not None:
                self._carried_shape = fcl.Convex(*self.carried_hull), np.eye(4)
            else:
                self._carried_shape = fcl.Box(self.carried_box[0]), self.carried_box[1]
        return self._carried_shape

    @property
    def carrying(self) -> bool:
        """Whether a box is carried in the collision checks (:meth:`carry_box`)."""
        return self.carried_box is not None

    def plan_to_pose(self, *, pose_world: np.ndarray, avoid_obstacles: bool = True, checked: bool = False) -> PlanResult:
        """Joint-space path (RRTConnect) to a TCP world pose [x, y, z, qw, qx, qy, qz] (carrying what
        :meth:`carry_box` set). ``checked``: the goal is one of the IK solutions with room at every joint
        (``ik_joint_margin_rad``), and the path is tested densely against the obstacles
        (:func:`aer.skills.checked_plans.path_is_clear`), planned again while it is not."""
        use_cloud = avoid_obstacles and self.use_point_cloud
        carrying = self.carrying
        # mplib 0.1.1 runs IK's collision check before it applies these flags: set them first
        self.planner.planning_world.set_use_point_cloud(use_cloud)
        self.planner.planning_world.set_use_attach(carrying)
        if checked:
            return plan_until_clear(self, use_cloud, lambda: plan_to_roomy_ik(self, _base_pose(pose_world), use_cloud, carrying))
        return self._plan(
            lambda: self.planner.plan_qpos_to_pose(
                _base_pose(pose_world),
                self.current_qpos(),
                time_step=self.base_env.control_timestep,
                use_point_cloud=use_cloud,
                use_attach=carrying,
                planning_time=self.config.rrt_time_s,
                wrt_world=True,
            )
        )

    def plan_straight(
        self, *, pose_world: np.ndarray, avoid_obstacles: bool = False, start_qpos: np.ndarray | None = None,
        max_tcp_speed_m_s: float | None = None,
    ) -> PlanResult:
        """Straight-line TCP path (screw motion) to a world pose, from the current joints or ``start_qpos``
        (e.g. the end of a plan not executed yet); obstacles ignored unless asked, and then the carried box
        (:meth:`carry_box`) avoids them too (mplib leaves it out unless told). ``max_tcp_speed_m_s``:
        slow the motion so that the TCP never moves faster (a motion into contact), m/s; None: joint limits only."""
        start = self.current_qpos() if start_qpos is None else np.asarray(start_qpos, np.float64)
        return self._plan(
            lambda: self.planner.plan_screw(
                _base_pose(pose_world),
                start,
                time_step=self.base_env.control_timestep,
                use_point_cloud=avoid_obstacles and self.use_point_cloud,
                use_attach=avoid_obstacles and self.carrying,
            ),
            max_tcp_speed_m_s,
        )

    def plan_straight_by(self, offset_world: np.ndarray, fractions: tuple[float, ...] = (1.0, 0.5, 0.25)) -> PlanResult:
        """Straight plan moving the TCP by ``offset_world`` (3,) metres, orientation kept, else by the next of ``fractions``
        of it (out of reach, a joint limit on the way): the first that exists or the last failure, timed over all tries."""
        tcp, spent = self.base_env.agent.tcp.pose, 0.0
        for fraction in fractions:
            plan = self.plan_straight(pose_world=np.concatenate([tcp.p[0].numpy() + fraction * np.asarray(offset_world), tcp.q[0].numpy()]))
            spent += plan.planning_time_s
            if plan.ok:
                break
        return dataclasses.replace(plan, planning_time_s=spent)

    def tcp_position_world(self, qpos: np.ndarray) -> np.ndarray:
        """(3,) world position of the TCP, metres, at arm joint positions ``qpos`` (7,) (forward kinematics)."""
        model = self.planner.pinocchio_model
        model.compute_forward_kinematics(self.planner.pad_qpos(np.asarray(qpos, np.float64).copy()))
        return np.asarray(model.get_link_pose(self.planner.link_name_2_idx[self.MOVE_GROUP])[:3]) + np.asarray(ROBOT_BASE_XYZ)

    def reachable(self, *, pose_world: np.ndarray, attempts: int = 4) -> bool:
        """Whether IK finds an arm configuration for a TCP world pose clear of the obstacle cloud and carried box."""
        self.planner.planning_world.set_use_point_cloud(self.use_point_cloud)
        self.planner.planning_world.set_use_attach(self.carrying)
        status, _ = self.planner.IK(_base_pose(pose_world), self.current_qpos(), n_init_qpos=attempts)
        return status == "Success"

    def plan_to_qpos(self, *, qpos: np.ndarray, avoid_obstacles: bool = True, checked: bool = False) -> PlanResult:
        """Joint-space path to joint positions ``qpos`` (7,), radians; ``checked`` as in :meth:`plan_to_pose`."""
        use_cloud = avoid_obstacles and self.use_point_cloud
        return plan_until_clear(self, checked and use_cloud, lambda: self.planner.plan_qpos_to_qpos(
            [np.asarray(qpos, np.float64)],
            self.current_qpos(),
            time_step=self.base_env.control_timestep,
            use_point_cloud=use_cloud,
            planning_time=self.config.rrt_time_s,
        ))

    def _set_limits(self, *, carrying: bool) -> None:
        """Time-parameterise the next plans at the configured fraction of the rated limits (mplib reads them at
        planning time), with ``carrying_accel_scale`` on top while an object is held."""
        cfg = self.config
        accel = cfg.joint_accel_scale * (cfg.carrying_accel_scale if carrying else 1.0)
        self.planner.joint_vel_limits = np.asarray(cfg.joint_speed_limits_rad_s, np.float64) * cfg.joint_speed_scale
        self.planner.joint_acc_limits = np.asarray(cfg.joint_accel_limits_rad_s2, np.float64) * accel

    def _plan(self, query, max_tcp_speed_m_s: float | None = None) -> PlanResult:
        self._set_limits(carrying=self.base_env.agent.attached() is not None)
        start = time.perf_counter()
        try:
            result = query()
        except Exception as err:  # mplib raises on degenerate inputs (e.g. a start state in collision)
            return _failed("planner_error", f"{type(err).__name__}: {err}", start)
        status = result.get("status", "")
        if status != "Success":
            return _failed(*_classify(status), start)
        if max_tcp_speed_m_s is not None:
            result = capped_tcp_speed(result, self.tcp_position_world, max_tcp_speed_m_s)
        positions, velocities = at_control_steps(result, self.base_env.control_timestep)
        return PlanResult("ok", "", positions, time.perf_counter() - start, velocities)

    # ------------------------------------------------------------- execution
    def execute(self, plan: PlanResult, stop_when=None) -> ExecutionResult:
        """Track ``plan`` with ``pd_joint_pos`` targets, one waypoint per control step, then hold briefly.

        ``stop_when``: an optional no-argument predicate checked after every control step (e.g. "the cup
        touches something"); when it holds, the arm stops where it is and ``stopped`` is True.
        """
        trajectory, velocities = plan.trajectory, plan.velocities
        steps = len(trajectory) + (self.config.settle_steps if len(trajectory) else 0)
        try:
            for i in range(steps):
                moving = i < len(trajectory) and velocities is not None
                self._feed_forward(velocities[i] if moving else None)
                self.step(trajectory[min(i, len(trajectory) - 1)])
                if stop_when is not None and stop_when():
                    self._feed_forward(None)
                    self.hold(self.config.settle_steps)
                    return ExecutionResult(i + 1 + self.config.settle_steps, (i + 1 + self.config.settle_steps) * self.base_env.control_timestep, True)
        finally:
            self._feed_forward(None)  # drives at rest between motions: a saved state holds no stale velocity target
        return ExecutionResult(steps, steps * self.base_env.control_timestep)

    def _feed_forward(self, qvel: np.ndarray | None) -> None:
        """Set the arm drives' velocity targets to ``qvel`` (7,) rad/s (None: zero). ``pd_joint_pos`` sets only
        position targets, and its damping then pulls against the motion: at the rated speeds the arm lagged
        its plan by up to 0.18 rad without the planned velocity fed forward."""
        joints = self.env_agent.controller.controllers["arm"].joints
        target = np.zeros(len(joints), np.float32) if qvel is None else np.asarray(qvel, np.float32)
        for joint, velocity in zip(joints, target):  # the PhysX joint itself: ManiSkill's setter costs ~0.6 ms a step
            joint._objs[0].set_drive_velocity_target(velocity[None])

    def hold(self, control_steps: int) -> ExecutionResult:
        """Keep the arm where it is for ``control_steps`` (e.g. to let objects settle)."""
        qpos = self.current_qpos()
        for _ in range(control_steps):
            self.step(qpos)
        return ExecutionResult(control_steps, control_steps * self.base_env.control_timestep)

    def step(self, qpos: np.ndarray) -> None:
        """One control step towards joint positions ``qpos`` (7,)."""
        if self.fast:
            self.base_env.advance(qpos)
        else:
            self.env.step(qpos)
        if self.on_step is not None:
            self.on_step()


def _base_pose(pose_world: np.ndarray) -> np.ndarray:
    pose = np.asarray(pose_world, np.float64).copy()
    pose[:3] = world_to_base(pose[:3])
    return pose


def _failed(status: str, reason: str, start: float) -> PlanResult:
    return PlanResult(status, reason, np.zeros((0, 7)), time.perf_counter() - start)


def _classify(mplib_status: str) -> tuple[str, str]:
    text = mplib_status or "no status"
    if "IK" in text:
        return "no_ik", text
    if "collision" in text.lower():
        return "start_in_collision", text
    return "no_path", text
