"""Single-step reorientation and placement of the grasped target, as in ReorientBot: the place primitive.

This module owns what happens between "the cup holds the target" and "the target rests at the goal":

- the direct place: the TCP goal is the goal object pose times the current grasp (``tcp_in_object``, the
  TCP pose in the object's model frame), tried for every yaw symmetry of the class and a few yaws within
  the success tolerance; RRTConnect (carrying the object as an attached box, around the camera's obstacle
  cloud) to a pre-place pose above it, a straight descent, release, a retreat along the cup axis, and back
  to observe (the motions: :mod:`aer.skills.place_motions`);
- when no direct place has a plan, the intermediate step (:mod:`aer.skills.place_intermediate`): release
  the object in an orientation chosen with the class's settle table (:mod:`aer.skills.settle`), pick it
  again with the grasp skill (its upward face first) and place it directly;
- the typed :class:`PlaceOutcome`; its settings are :class:`~aer.skills.place_config.PlaceConfig`.
  Failures of the world are outcomes, never exceptions.

Frames: world metres, table top z = 0; poses as (4, 4) float64 homogeneous matrices. The TCP's +z is the
cup axis, pointing out of the cup.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from aer.skills.place_config import PlaceConfig, RegraspSettings
from aer.skills.place_intermediate import intermediate
from aer.skills.place_motions import (
    PlaceTally,
    execute_release,
    goal_tcp_candidates,
    plan_carrying,
    plan_release,
    pose7,
    return_to_observe,
    set_scene_obstacles,
    tcp_pose,
)
from aer.skills.settle import SettleTable, lowest_z
from aer_tasks.objects import bbox_min_max, yaw_symmetry
from aer_tasks.poses import pose_from_rotation, quat_yaw, yaw_rotation

if TYPE_CHECKING:
    from aer.skills.motion import SuctionArm

__all__ = ["PlaceConfig", "PlaceOutcome", "place"]

GOAL_BOX_SHRINK_M = 0.01
""":func:`goal_blockers` counts obstacle voxels this far inside the target's bounding box at the goal, metres: as
much as the carried box is shrunk (:func:`~aer.skills.place_motions.carried_box`), so a voxel counted is one
the carried box hits there; the table's voxel centres lie within 5 mm of its top."""
GOAL_BLOCKER_MIN_VOXELS = 5
"""An object counts as lying on the goal from this many obstacle voxels (1 cm) inside that box: a lump, not a stray voxel."""
LIFT_CLEAR_SLACK_M = 0.005
""":func:`lift_clear` leaves an object this little short of its clearance where it is, metres (below the
grasp estimate's error; the arm tracks a raise to within about a millimetre)."""


@dataclass(frozen=True)
class PlaceOutcome:
    """What one place did."""

    status: str
    """'ok' (the task's success holds), or the failure: 'no_grasp' (the target is not held at the start),
    'goal_occupied' (no direct plan, and another object lies where the target would stand at the goal: no
    grasp can place it), 'goal_unreachable' (no direct plan, and no release is predicted to settle where a
    top-face regrasp reaches the goal, or no settle table was given), 'no_intermediate' (no release candidate
    or free spot had a plan, or the regrasped object still had no direct plan after ``max_intermediate_tries``),
    'regrasp_failed', 'pose_estimation_failed', 'dropped' (the object fell from the cup), 'placed_off_goal'
    (released, but outside the task's tolerance)."""
    reason: str
    """Detail of a failure ('' when ok)."""
    used_intermediate: bool
    """Whether the object was released at an intermediate pose and regrasped."""
    tries: int
    """Intermediate releases made."""
    sim_time_s: float
    """Simulated robot execution time, seconds."""
    planning_time_s: float
    """Wall time spent planning (IK included), seconds."""
    goal_distance_m: float
    """Target's final distance from the goal pose, metres."""
    goal_angle_deg: float
    """Target's final angle from the goal pose (modulo yaw symmetry), degrees."""


def place(
    planner: SuctionArm, *, config: PlaceConfig, tcp_in_object: np.ndarray, settle: SettleTable | None = None,
    regrasp: RegraspSettings | None = None,
) -> PlaceOutcome:
    """Reorient and place the held target at the task's goal pose; the arm ends at its observe pose.

    ``tcp_in_object``: (4, 4) TCP pose in the target's model frame, from the pose estimate made when the
    grasp was made (``GraspOutcome.tcp_in_object``); :func:`aer.skills.place_motions.true_tcp_in_object`
    gives the oracle's.

    ``settle`` is the target class's table (:func:`aer.skills.settle.settle_table`); without it the
    intermediate step is not tried; ``regrasp`` is what the regrasp after it reuses of the episode's pick
    (``EpisodeConfig.regrasp``: its grasp, pose estimate and second look; None: their defaults). Obstacles
    are taken from a fresh top-camera frame (robot and target
    excluded).
    """
    task, tally = planner.base_env, PlaceTally(tcp_in_object=np.asarray(tcp_in_object, np.float64))
    regrasp = regrasp or RegraspSettings()
    if task.agent.attached() is not task.target:
        return _outcome(task, tally, "no_grasp", "the cup does not hold the target", False, 0)
    set_scene_obstacles(planner)
    lift_clear(planner, config, tally)
    status, reason = _place_direct(planner, config, tally)
    tries = 0
    if status == "no_plan" and (blockers := goal_blockers(planner)) >= GOAL_BLOCKER_MIN_VOXELS:
        status, reason = "goal_occupied", f"{reason}; another object fills {blockers} voxels of the target's box at the goal"
    if status == "no_plan" and settle is None:
        status, reason = "goal_unreachable", reason + "; no settle table: intermediate step not tried"
    while status == "no_plan" and tries < config.max_intermediate_tries:
        status, reason, released = intermediate(planner, config, settle, tally, regrasp)
        tries += int(released)
        if status == "regrasped":
            set_scene_obstacles(planner)
            status, reason = _place_direct(planner, config, tally)
    if status == "no_plan":  # the regrasped object still had no direct plan (or no intermediate step was allowed)
        status, reason = "no_intermediate", f"after {tries} intermediate release{'' if tries == 1 else 's'}, {reason}"
    return_to_observe(planner, tally, may_disturb=status != "placed")
    if status == "placed":
        _wait_until_at_rest(planner, tally)
    return _outcome(task, tally, status, reason, tries > 0, tries)


def lift_clear(planner: SuctionArm, config: PlaceConfig, tally: PlaceTally) -> None:
    """Raise the held object straight up until its lowest point, as the grasp estimate puts it, is
    ``carry_clearance_m`` above the table, or by a checked carrying plan where no straight one goes there;
    left as it is when neither has a plan (``PlaceConfig.carry_clearance_m``)."""
    task = planner.base_env
    tcp = tcp_pose(task)
    held = tcp @ np.linalg.inv(tally.tcp_in_object)
    rise = config.carry_clearance_m - (held[2, 3] + lowest_z(held[:3, :3], *bbox_min_max(task.model_ids[task.target_index], task._asset_set)))
    if rise <= LIFT_CLEAR_SLACK_M:
        return
    up = tcp.copy()
    up[2, 3] += rise
    plan = tally.plan(planner.plan_straight(pose_world=pose7(up)))
    if not plan.ok:
        plan = tally.plan(plan_carrying(planner, up, config, tally))
    if plan.ok:
        tally.sim_time_s += planner.execute(plan).sim_time_s


def _place_direct(planner: SuctionArm, config: PlaceConfig, tally: PlaceTally) -> tuple[str, str]:
    """Plan and execute the place from the current grasp; 'no_plan' when no goal candidate has one."""
    task = planner.base_env
    reasons = []
    for tcp_goal in goal_tcp_candidates(task, tally.tcp_in_object, config):
        plans = plan_release(planner, tcp_goal, config, tally)
        if isinstance(plans, str):
            reasons.append(plans)
            continue
        status, reason = execute_release(planner, plans, config, tally, final="placed")
        if status != "blocked":
            return status, reason
        reasons.append("blocked")
    return "no_plan", "direct place: " + ", ".join(sorted(set(reasons)))


def goal_blockers(planner: SuctionArm) -> int:
    """Voxels of the obstacle cloud (the scene without the target) inside the target's bounding box at the goal,
    shrunk by ``GOAL_BOX_SHRINK_M`` per side, at the yaw symmetry that leaves fewest (0: the goal is free)."""
    task = planner.base_env
    model_id = task.model_ids[task.target_index]
    lo, hi = bbox_min_max(model_id, task._asset_set)
    goal_p, goal_q = task.goal_pose()
    cloud, order = planner.obstacle_cloud_world(), yaw_symmetry(model_id, task._asset_set)
    counts = []
    for k in range(order):
        goal = pose_from_rotation(goal_p, yaw_rotation(quat_yaw(goal_q) + 2 * np.pi * k / order))
        local = (cloud - goal[:3, 3]) @ goal[:3, :3]
        counts.append(int(np.all((local > lo + GOAL_BOX_SHRINK_M) & (local < hi - GOAL_BOX_SHRINK_M), axis=1).sum()))
    return min(counts)


def _wait_until_at_rest(planner: SuctionArm, tally: PlaceTally, max_steps: int = 60) -> None:
    """Hold the arm until the released target rests (success is judged on a resting object), at most
    ``max_steps`` control steps (3 s)."""
    target = planner.base_env.target
    for _ in range(max_steps):
        if float(target.linear_velocity[0].norm()) < 0.01 and float(target.angular_velocity[0].norm()) < 0.1:
            return
        tally.sim_time_s += planner.hold(1).sim_time_s


def _outcome(task, tally: PlaceTally, status: str, reason: str, used_intermediate: bool, tries: int) -> PlaceOutcome:
    distance, angle = task.goal_error()
    if status == "placed":
        success = bool(task.evaluate()["success"][0])
        status, reason = ("ok", "") if success else ("placed_off_goal", f"goal error {distance:.3f} m, {angle:.1f} deg")
    return PlaceOutcome(status, reason, used_intermediate, tries, tally.sim_time_s, tally.planning_time_s, distance, angle)
