"""The push, AE-Reorient's exploration action: the cup stays vertical and moves parallel to the table.

Sequence: plan around the obstacles to a pre-push pose above the start -> descend to push height ->
straight 20 cm along the direction (contact with the pile is the point: no obstacle avoidance here) ->
lift -> back to the observe pose. The approach, the descent and the push segment are all planned before
the arm moves (each from the planned end of the one before), so a push that cannot be planned leaves the
arm and the scene as they were. The lift is planned from where the push really ended (contact may
deflect the arm). Never raises for a failure of the world: a step without a plan ends the push with that
step's status, after which the arm is sent back to observe if it moved.

``free_motion='teleported'`` (the branching collector's fidelity trade, never an episode's): the two moves
through free space, the approach to the pre-push pose and the way back to observe, are not simulated:
the arm is put at the approach's IK goal (found around the obstacles, as the approach's) and, after the
lift, at observe, where it holds ``TELEPORT_SETTLE_S`` so that the pile settles as long as during the
way back. The descent, the push segment and the lift, the moves that touch the pile, run as always.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from aer import geometry
from aer.config import check

if TYPE_CHECKING:
    from aer.skills.motion import SuctionArm

FreeMotion = Literal["simulated", "teleported"]

PUSH_LENGTH_M = 0.20
"""The paper's push: 20 cm parallel to the table."""
STRAIGHT_GOAL_TOLERANCE_M = 0.03
"""A planned descent or push segment whose last waypoint puts the TCP farther than this from its goal is
refused, metres: mplib 0.1.1's screw plan reports success for paths that stop short near the reach limit
(a 20 cm push from 0.70 m planned 'ok' and swept 10.6 cm). Good plans end 0.4-1.1 cm from their goal
(40 random valid pushes of a training scene), hence 3 cm."""
TELEPORT_SETTLE_S = 1.0
"""Hold at observe after a teleported way back, seconds: the simulated way back from the lift takes
1.1 s on average (8 pushes of a training pile), during which a jostled pile settles."""


@dataclass(frozen=True)
class PushConfig:
    """Geometry of a push (shared by the push primitive and the action mask)."""

    length_m: float = PUSH_LENGTH_M
    """Length of the straight push segment, metres."""
    height_m: float = 0.015
    """Cup tip height above the table while pushing, metres."""
    approach_clearance_m: float = 0.15
    """Height of the pre-push pose above the push height, metres."""
    lift_m: float = 0.15
    """Lift after the push, metres."""
    moved_threshold_m: float = 0.005
    """An object whose position changed by more than this counts as moved, metres."""
    speed_m_s: float = 0.25
    """Largest TCP speed along the push segment, m/s (the approach, descent, lift and return run at the
    joint limits): pushed faster, a lone box slides on after the cup stops."""

    def __post_init__(self):
        check(0 < self.length_m <= 0.4, "length_m", f"must be in (0, 0.4] m, got {self.length_m}")
        check(0 < self.height_m < 0.2, "height_m", f"must be in (0, 0.2) m, got {self.height_m}")
        check(self.approach_clearance_m > 0 and self.lift_m > 0, "approach_clearance_m", "clearances must be > 0")
        check(self.moved_threshold_m > 0, "moved_threshold_m", "must be > 0")
        check(self.speed_m_s > 0, "speed_m_s", f"must be > 0 m/s, got {self.speed_m_s}")


@dataclass(frozen=True)
class PushOutcome:
    """What one push did."""

    status: str
    """'ok', or the step that had no plan: 'no_plan_approach', 'no_plan_descend', 'no_plan_push',
    'no_plan_lift'; 'no_plan_return' when only the way back to observe failed."""
    reason: str
    """Planner detail of a failure ('' when ok)."""
    direction: int
    """Direction index, 0..15."""
    start_xy: tuple[float, float]
    """Commanded start of the push segment, world metres."""
    executed_length_m: float
    """TCP displacement along the push direction during the push segment, metres."""
    lateral_error_m: float
    """TCP's sideways offset from the commanded line at the end of the push segment, metres."""
    moved: tuple[int, ...]
    """Indices of the task's objects that moved by more than ``moved_threshold_m``."""
    sim_time_s: float
    """Simulated robot execution time, seconds."""
    planning_time_s: float
    """Wall time spent planning, seconds."""

    @property
    def swept(self) -> bool:
        """Whether the push segment ran. It did unless the approach, descent or push segment had no plan,
        in which case the arm never moved (all three are planned before it does)."""
        return self.status not in ("no_plan_approach", "no_plan_descend", "no_plan_push")


@dataclass
class _Tally:
    sim_time_s: float = 0.0
    planning_time_s: float = 0.0
    push_start: np.ndarray | None = None
    push_end: np.ndarray | None = None


def push_action(
    planner: SuctionArm, action: int, window: geometry.RoiWindow, *, config: PushConfig, observe_qpos: np.ndarray,
    obstacles: np.ndarray | None, free_motion: FreeMotion = "simulated",
) -> PushOutcome:
    """Execute the push of flat action index ``action`` (``geometry.decode_action``: direction and start
    cell of the ROI ``window``); the keywords are :func:`push`'s."""
    direction, row, col = geometry.decode_action(int(action))
    start_xy = window.cell_to_world(np.array([row, col]))
    return push(planner, start_xy=start_xy, direction=int(direction), config=config, observe_qpos=observe_qpos, obstacles=obstacles,
                free_motion=free_motion)


def push(
    planner: SuctionArm, *, start_xy: np.ndarray, direction: int, config: PushConfig, observe_qpos: np.ndarray,
    obstacles: np.ndarray | None, free_motion: FreeMotion = "simulated",
) -> PushOutcome:
    """Execute one push in ``planner``'s env.

    ``start_xy``: (2,) world start of the push segment, metres; ``direction``: index 0..15;
    ``obstacles``: (N, 3) world points the approach avoids (the camera's cloud without the robot), or None;
    ``free_motion``: 'simulated', or 'teleported' (module docstring).
    """
    from aer.skills.motion import cup_down_quat

    task = planner.base_env
    planner.set_obstacles(obstacles)
    before = _object_positions(task)
    unit = geometry.direction_vector(direction)
    start = np.array([*start_xy, config.height_m])
    end = start + np.array([*(unit * config.length_m), 0.0])
    quat = cup_down_quat(0.0)
    above = start + [0.0, 0.0, config.approach_clearance_m]
    tally = _Tally()
    teleported = free_motion == "teleported"
    status, reason, plans = _plan_until_contact(
        planner, above=above, start=start, end=end, quat=quat, tally=tally, speed=config.speed_m_s, teleported=teleported
    )
    if status == "ok":
        for name, plan in plans:
            if name == "push":
                tally.push_start = _tcp_xy(task)
            if name == "approach" and teleported:
                tally.sim_time_s += _teleport(planner, plan.trajectory[-1], settle_s=0.0)
            else:
                tally.sim_time_s += planner.execute(plan).sim_time_s
        tally.push_end = _tcp_xy(task)
        lift = planner.plan_straight(pose_world=np.concatenate([end + [0, 0, config.lift_m], quat]))
        tally.planning_time_s += lift.planning_time_s
        if lift.ok:
            tally.sim_time_s += planner.execute(lift).sim_time_s
        else:
            status, reason = "no_plan_lift", lift.reason
        if teleported:
            tally.sim_time_s += _teleport(planner, observe_qpos, settle_s=TELEPORT_SETTLE_S)
            return _outcome(status, reason, direction, start_xy, unit, tally, before, _object_positions(task), config)
        back = planner.plan_to_qpos(qpos=observe_qpos, avoid_obstacles=False)
        tally.planning_time_s += back.planning_time_s
        if back.ok:
            tally.sim_time_s += planner.execute(back).sim_time_s
        elif status == "ok":
            status, reason = "no_plan_return", back.reason
    return _outcome(status, reason, direction, start_xy, unit, tally, before, _object_positions(task), config)


def _plan_until_contact(planner: SuctionArm, *, above, start, end, quat, tally: _Tally, speed: float, teleported: bool):
    """Plan the approach (around obstacles; ``teleported``: only its IK goal, a one-waypoint plan), the
    descent and the push segment, each from the planned end of the one before, executing nothing. Returns
    (status, reason, [(name, plan), ...]): 'ok' with the three plans, or the first step without a plan
    ('no_plan_approach', ...) and no plans."""
    goal = np.concatenate([above, quat])
    approach = _ik_goal(planner, goal) if teleported else planner.plan_to_pose(pose_world=goal, avoid_obstacles=True)
    plans = [("approach", approach)]
    tally.planning_time_s += approach.planning_time_s
    if approach.ok:
        for name, goal in (("descend", start), ("push", end)):
            plan = planner.plan_straight(
                pose_world=np.concatenate([goal, quat]), start_qpos=plans[-1][1].trajectory[-1], max_tcp_speed_m_s=speed if name == "push" else None
            )
            tally.planning_time_s += plan.planning_time_s
            plans.append((name, plan))
            if not plan.ok:
                break
            miss = float(np.linalg.norm(planner.tcp_position_world(plan.trajectory[-1]) - goal))
            if miss > STRAIGHT_GOAL_TOLERANCE_M:  # mplib's screw plan drifts off the line near the reach limit
                return f"no_plan_{name}", f"the straight plan ends {100 * miss:.1f} cm from its goal", []
    name, last = plans[-1]
    if not last.ok:
        return f"no_plan_{name}", last.reason, []
    return "ok", "", plans


def _ik_goal(planner: SuctionArm, pose_world: np.ndarray):
    """A one-waypoint ``PlanResult`` at the IK solution for ``pose_world`` that clears the obstacles and is
    nearest the arm's joints (of the goal set the simulated approach's RRT-Connect plans to, the one its
    trees join most often), or 'no_ik'."""
    from aer.skills.motion import PlanResult, world_to_base

    started = time.perf_counter()
    planner.planner.planning_world.set_use_point_cloud(planner.use_point_cloud)  # before IK (mplib 0.1.1)
    planner.planner.planning_world.set_use_attach(False)
    goal, now = np.concatenate([world_to_base(pose_world[:3]), pose_world[3:]]), planner.current_qpos()
    status, solutions = planner.planner.IK(goal, now)
    elapsed = time.perf_counter() - started
    if status != "Success":
        return PlanResult("no_ik", status, np.zeros((0, 7)), elapsed)
    nearest = min(solutions, key=lambda q: float(np.linalg.norm(np.asarray(q)[:7] - now[:7])))
    return PlanResult("ok", "", np.asarray(nearest, np.float64)[None, :7], elapsed)


def _teleport(planner: SuctionArm, qpos: np.ndarray, settle_s: float) -> float:
    """Put the arm at rest at joint positions ``qpos`` (7,) without simulating the way there, then hold it
    there one control step and ``settle_s`` more (drives at the new position). Returns the simulated time held, seconds."""
    import torch

    robot = planner.robot
    robot.set_qpos(torch.as_tensor(np.asarray(qpos, np.float32)[None]))
    robot.set_qvel(torch.zeros_like(robot.get_qvel()))
    return planner.hold(1 + round(settle_s / planner.base_env.control_timestep)).sim_time_s


def _outcome(status, reason, direction, start_xy, unit, tally: _Tally, before, after, config: PushConfig) -> PushOutcome:
    executed = lateral = 0.0
    if tally.push_start is not None and tally.push_end is not None:
        executed = float(np.dot(tally.push_end - tally.push_start, unit))
        offset = tally.push_end - np.asarray(start_xy)
        lateral = float(abs(unit[0] * offset[1] - unit[1] * offset[0]))
    moved = tuple(int(i) for i in np.nonzero(np.linalg.norm(after - before, axis=1) > config.moved_threshold_m)[0])
    return PushOutcome(
        status, reason, int(direction), (float(start_xy[0]), float(start_xy[1])), executed, lateral, moved,
        tally.sim_time_s, tally.planning_time_s,
    )


def _tcp_xy(task) -> np.ndarray:
    return task.agent.tcp.pose.p[0, :2].numpy().astype(np.float64)


def _object_positions(task) -> np.ndarray:
    return np.stack([o.pose.p[0].numpy() for o in task.objects]).astype(np.float64)
