"""The arm motions of the place primitive, shared by the direct place and the intermediate step: plan to a
release pose carrying the held object, descend, let go, retreat, and go back to observe; with the tally of
robot time and planning time they cost.

Frames: world metres, table top z = 0; poses are (4, 4) float64 homogeneous matrices. The TCP's +z is the
cup axis, pointing out of the cup. ``tcp_in_object`` is the (4, 4) TCP pose in the held object's model
frame (the grasp).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from aer.skills.place_config import PlaceConfig
from aer.vision.heightmap import CameraFrame, obstacle_points
from aer_tasks.objects import CATALOGUE, bbox_min_max
from aer_tasks.poses import pose7, pose_from_rotation, quat_yaw, sim_pose_matrix, yaw_rotation

if TYPE_CHECKING:
    from aer.skills.motion import PlanResult, SuctionMotionPlanner


@dataclass
class PlaceTally:
    """What one place has cost so far, and the grasp it currently holds the target by."""

    tcp_in_object: np.ndarray
    """(4, 4) TCP pose in the target's model frame, as estimated when the current grasp was made."""
    sim_time_s: float = 0.0
    """Simulated robot execution time, seconds."""
    planning_time_s: float = 0.0
    """Wall time spent planning (IK included), seconds."""

    def plan(self, result: PlanResult) -> PlanResult:
        """Count ``result``'s planning time; return it."""
        self.planning_time_s += result.planning_time_s
        return result


def goal_tcp_candidates(task, tcp_in_object: np.ndarray, config: PlaceConfig) -> list[np.ndarray]:
    """(4, 4) TCP world poses that put the held object at the goal (lifted by ``release_clearance_m``),
    one per yaw symmetry of the class and yaw offset, offsets 0 first."""
    goal_p, goal_q = task.goal_pose()
    order = CATALOGUE[task.model_ids[task.target_index]].yaw_symmetry
    base_yaw = quat_yaw(goal_q)
    position = goal_p + [0.0, 0.0, config.release_clearance_m]
    poses = []
    for offset in config.goal_yaw_offsets_deg:
        for k in range(order):
            yaw = base_yaw + 2 * np.pi * k / order + np.deg2rad(offset)
            poses.append(pose_from_rotation(position, yaw_rotation(yaw)) @ tcp_in_object)
    return poses


def plan_release(planner: SuctionMotionPlanner, tcp_release: np.ndarray, config: PlaceConfig, tally: PlaceTally):
    """(approach, descent) plans to ``tcp_release`` (4, 4): RRTConnect to ``approach_m`` above it, then a
    straight descent planned from the approach's last waypoint; or the failing step's status (str)."""
    above = tcp_release.copy()
    above[2, 3] += config.approach_m
    approach = tally.plan(plan_carrying(planner, above, config, tally))
    if not approach.ok:
        return approach.status
    descent = tally.plan(planner.plan_straight(pose_world=pose7(tcp_release), start_qpos=approach.trajectory[-1]))
    return (approach, descent) if descent.ok else "no_descent"


def execute_release(planner, plans, config: PlaceConfig, tally: PlaceTally, final: str) -> tuple[str, str]:
    """Execute the (approach, descent) ``plans``, release the object, let it settle and retreat; returns
    (``final``, '') or ('dropped', reason) when the object fell before the release."""
    for plan in plans:
        tally.sim_time_s += planner.execute(plan).sim_time_s
    if planner.base_env.agent.attached() is None:
        return "dropped", "the object fell from the cup before the release"
    planner.base_env.agent.release()
    tally.sim_time_s += planner.hold(config.settle_steps).sim_time_s
    _retreat(planner, config, tally)
    return final, ""


def _retreat(planner: SuctionMotionPlanner, config: PlaceConfig, tally: PlaceTally) -> None:
    """Back the cup off along its axis, then lift it; a missing straight plan skips that segment."""
    tcp = tcp_pose(planner.base_env)
    back = tcp.copy()
    back[:3, 3] -= config.retreat_m * tcp[:3, 2]
    up = back.copy()
    up[2, 3] += config.lift_m
    for pose in (back, up):
        plan = tally.plan(planner.plan_straight(pose_world=pose7(pose)))
        if plan.ok:
            tally.sim_time_s += planner.execute(plan).sim_time_s


def return_to_observe(planner: SuctionMotionPlanner, tally: PlaceTally) -> None:
    """Move the arm to its observe pose (out of the camera's view), ignoring obstacles."""
    observe = planner.base_env.agent.keyframes["observe"].qpos
    plan = tally.plan(planner.plan_to_qpos(qpos=observe, avoid_obstacles=False))
    if plan.ok:
        tally.sim_time_s += planner.execute(plan).sim_time_s


def plan_carrying(planner: SuctionMotionPlanner, tcp_goal: np.ndarray, config: PlaceConfig, tally: PlaceTally) -> PlanResult:
    """RRTConnect to a TCP world pose around the obstacle cloud, with the held object's bounding box
    attached to the TCP in the collision checks (``carry_attached_box``)."""
    carry = config.carry_attached_box and planner.base_env.agent.attached() is not None
    if carry:
        planner.carry_box(*_attached_box(planner.base_env, tally.tcp_in_object))
    else:
        planner.carry_box(None)
    return planner.plan_to_pose(pose_world=pose7(tcp_goal))


def _attached_box(task, tcp_in_object: np.ndarray, shrink_m: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """(3,) size, metres, and (4, 4) pose in the TCP frame of the held object's bounding box, shrunk by
    ``shrink_m`` per side so that the face under the cup does not count as touching the cup."""
    lo, hi = bbox_min_max(task.model_ids[task.target_index], task._asset_set)
    centre = np.eye(4)
    centre[:3, 3] = (lo + hi) / 2
    box_in_tcp = np.linalg.inv(tcp_in_object) @ centre
    return np.maximum(hi - lo - 2 * shrink_m, 0.005), box_in_tcp


def set_scene_obstacles(planner: SuctionMotionPlanner) -> None:
    """Obstacles from a fresh top-camera frame, without the robot's links and the target."""
    task = planner.base_env
    frame = CameraFrame.from_observation(task.get_obs())
    planner.set_obstacles(obstacle_points(frame, task.robot_seg_ids + [seg_id(task.target)]))


def ik_ok(planner: SuctionMotionPlanner, tcp_pose_world: np.ndarray, tally: PlaceTally) -> bool:
    """Whether IK reaches the (4, 4) TCP world pose; its wall time counts as planning."""
    start = time.perf_counter()
    ok = planner.reachable(pose_world=pose7(tcp_pose_world))
    tally.planning_time_s += time.perf_counter() - start
    return ok


def true_tcp_in_object(task) -> np.ndarray:
    """(4, 4) TCP pose in the target's model frame (the grasp), metres, from the simulator's true pose:
    the oracle (tests, ablations); the pipeline passes the estimate made at grasp time instead."""
    return np.linalg.inv(sim_pose_matrix(task.target.pose)) @ tcp_pose(task)


def tcp_pose(task) -> np.ndarray:
    """(4, 4) TCP world pose now."""
    return sim_pose_matrix(task.agent.tcp.pose)


def seg_id(actor) -> int:
    """The actor's per-scene segmentation id (its pixels' value in the camera's segmentation)."""
    return int(actor._objs[0].per_scene_id)
