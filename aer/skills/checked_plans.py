"""Plans checked more closely than mplib checks them (``checked=True`` in
:meth:`aer.skills.motion.SuctionArm.plan_to_pose` and ``plan_to_qpos``), for moves beside
objects the arm must not touch, such as one it has just placed:

- the path is tested against the obstacle cloud every ``MotionConfig.dense_check_rad``, and planned again
  while it crosses it (OMPL validates an RRT edge only every ~0.15 rad, and the time-parameterised spline
  leaves the validated edges besides);
- a carried box is tested against the arm's own links too, which mplib leaves out;
- a pose's goal is an IK solution with ``MotionConfig.ik_joint_margin_rad`` of room at every joint when
  one has a path (mplib takes any solution, folded arms at joint limits included).

Joint positions are (7,) float64 radians, arm joints 1-7. ``planner`` is the
:class:`~aer.skills.motion.SuctionArm` asking (this module is imported by it, not the reverse).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from aer_tasks.poses import pose_matrix, rotation_to_quat


def plan_until_clear(planner, checked: bool, query: Callable[[], dict]):
    """``query``'s ``PlanResult`` (an mplib planning call); when ``checked``, planned up to ``checked_tries``
    times until :func:`path_is_clear`, else 'no_clear_path'. The planning time counts every try and check."""
    if not checked:
        return planner._plan(query)
    spent = 0.0
    for _ in range(planner.config.checked_tries):
        result = planner._plan(query)
        start = time.perf_counter()
        clear = result.ok and path_is_clear(planner, result.trajectory)
        spent += result.planning_time_s + time.perf_counter() - start
        if not result.ok or clear:
            return dataclasses.replace(result, planning_time_s=spent)
    reason = f"{planner.config.checked_tries} plans crossed the obstacle cloud, or swung the carried box into the arm, between RRT checks"
    return dataclasses.replace(result, status="no_clear_path", reason=reason, trajectory=np.zeros((0, 7)), planning_time_s=spent, velocities=None)


def path_is_clear(planner, trajectory: np.ndarray) -> bool:
    """Whether the arm (and the carried box) stays clear of the obstacle cloud along ``trajectory`` (T, 7)
    from the current joints, and the carried box clear of the arm's own links (:func:`carried_box_hits_arm`),
    tested every ``dense_check_rad`` of the largest joint step."""
    waypoints = np.vstack([planner.current_qpos()[None], trajectory])
    steps = np.ceil(np.abs(np.diff(waypoints, axis=0)).max(axis=1) / planner.config.dense_check_rad).astype(int)
    mp = planner.planner
    for a, b, n in zip(waypoints[:-1], waypoints[1:], steps):
        for t in np.arange(1, n + 1) / max(n, 1):
            qpos = a + t * (b - a)
            if mp.check_for_env_collision(mp.robot, qpos, with_point_cloud=True, use_attach=planner.carrying):
                return False
            if planner.carried_box is not None and carried_box_hits_arm(planner, qpos):
                return False
    return True


LINKS_RIGID_WITH_CUP = ("panda_link7", "suction_cup")
"""Links that joint 7 does not move relative to the cup: a held object keeps its pose to them, so it is never
tested against them (link 8 and the TCP carry no collision geometry)."""


def carried_box_hits_arm(planner, qpos: np.ndarray) -> bool:
    """Whether the carried object overlaps one of the arm's links from the base to link 6 at arm joints
    ``qpos`` (7,), radians: its convex hull (``planner.carried_hull``) when the planner has it, else its box
    (``planner.carried_box``). mplib 0.1.1 checks an attached box against the world only, not against the
    robot it hangs on (a 0.6 m box at the TCP gives no self-collision): a held sugar box was knocked out of
    the cup by link 2 so. The box alone is too coarse beside the wrist: a bleach bottle held on its curved
    side has its box overlap link 5 where it hangs (its hull clear), so that every path failed at its first
    step. The robot model's joints are restored."""
    from mplib.pymp.collision_detection import fcl

    mp = planner.planner
    shape, shape_in_tcp = planner.carried_shape()
    saved = mp.robot.get_qpos()
    mp.robot.set_qpos(mp.pad_qpos(np.asarray(qpos, np.float64).copy()), True)
    try:
        tcp = mp.pinocchio_model.get_link_pose(mp.link_name_2_idx[planner.MOVE_GROUP])  # base frame, like the links
        pose = pose_matrix(tcp[:3], tcp[3:]) @ shape_in_tcp
        carried = fcl.CollisionObject(shape, pose[:3, 3], rotation_to_quat(pose[:3, :3]))
        model = mp.robot.get_fcl_model()
        request = fcl.CollisionRequest()
        return any(
            fcl.collide(carried, link, request).is_collision()
            for name, link in zip(model.get_collision_link_names(), model.get_collision_objects())
            if name not in LINKS_RIGID_WITH_CUP
        )
    finally:
        mp.robot.set_qpos(saved, True)


def plan_to_roomy_ik(planner, pose_base: np.ndarray, use_cloud: bool, carrying: bool) -> dict:
    """mplib's plan to a TCP pose in the base frame [x, y, z, qw, qx, qy, qz]: to the IK solutions that keep
    every joint ``ik_joint_margin_rad`` inside its limits first, then (no such solution, or no path to
    one) to any solution."""
    current = planner.current_qpos()
    status, solutions = planner.planner.IK(pose_base, current)
    if status != "Success":
        return {"status": status}
    limits = np.asarray(planner.planner.joint_limits[:7])
    margin = [min(np.min(q[:7] - limits[:, 0]), np.min(limits[:, 1] - q[:7])) for q in solutions]
    roomy = [q for q, m in zip(solutions, margin) if m >= planner.config.ik_joint_margin_rad]

    def plan(goals: list[np.ndarray]) -> dict:
        return planner.planner.plan_qpos_to_qpos(
            goals, current, time_step=planner.base_env.control_timestep, use_point_cloud=use_cloud, use_attach=carrying,
            planning_time=planner.config.rrt_time_s,
        )

    result = plan(roomy) if roomy else None
    if result is None or (result.get("status") != "Success" and len(roomy) < len(solutions)):
        result = plan(solutions)
    return result
