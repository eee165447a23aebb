"""Single-step reorientation and placement of the grasped target, as in ReorientBot.

This module owns what happens between "the cup holds the target" and "the target rests at the goal":

- the direct place: the TCP goal is the goal object pose times the current grasp's object -> TCP
  transform, tried for every yaw symmetry of the class and a few yaws within the success tolerance;
  RRTConnect (carrying the object as an attached box, around the camera's obstacle cloud) to a pre-place
  pose above it, a straight descent, release, a retreat along the cup axis, and back to observe;
- the intermediate step, when no direct place has a plan: release the object in a chosen orientation on a
  free spot of a reorientation area, let it settle, estimate its new pose from a fresh camera frame, regrasp
  its top face and place it directly. The intermediate pose is chosen from what is known before acting:
  IK feasibility and the per-class :class:`SettleTable` (how each release orientation settles, simulated
  once on an empty table and cached on disk under ``aer_tasks.agent.cache_dir()``);
- :class:`PlaceConfig` and the typed :class:`PlaceOutcome`. Failures of the world are outcomes, never
  exceptions.

Frames: world metres, table top z = 0; poses as (4, 4) float64 homogeneous matrices unless named
``*_pose7`` ([x, y, z, qw, qx, qy, qz]). The TCP's +z is the cup axis, pointing out of the cup.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from aer.config import check
from aer.vision.heightmap import CameraFrame, obstacle_points
from aer.skills.motion import cup_down_quat
from aer.vision.pose_estimation import PoseEstimationConfig, pose_matrix, target_pose
from aer_tasks.agent import cache_dir
from aer_tasks.layout import ROBOT_BASE_XYZ
from aer_tasks.objects import CATALOGUE, bbox_min_max

if TYPE_CHECKING:
    from aer.skills.motion import PlanResult, SuctionMotionPlanner

UP_DIRECTIONS = tuple(
    tuple(float(c) / np.sqrt(i * i + j * j + k * k) for c in (i, j, k))
    for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)
)
"""The 26 candidate release orientations, as the model-frame direction that points up at release: the
6 face normals, 12 edge and 8 corner directions of the bounding box (unit vectors)."""


@dataclass(frozen=True)
class PlaceConfig:
    """Geometry, budgets and perception of the place primitive."""

    approach_m: float = 0.06
    """Height of the pre-place (and pre-release) pose above the release pose; the last part is straight, metres."""
    release_clearance_m: float = 0.005
    """Gap between the object's lowest point and the table when the cup releases it at the goal, metres."""
    intermediate_clearance_m: float = 0.01
    """The same gap when releasing at the intermediate pose (the settle table is simulated with it), metres."""
    retreat_m: float = 0.06
    """Straight retreat of the cup along its own axis, away from the released object, metres."""
    lift_m: float = 0.10
    """Straight lift after the retreat (and after a regrasp), metres."""
    goal_yaw_offsets_deg: tuple[float, ...] = (0.0, -10.0, 10.0)
    """Goal yaws tried around each symmetric equivalent of the goal yaw (within the task's 15 deg), degrees."""
    settle_steps: int = 30
    """Control steps held after a release for the object to come to rest (20 Hz: 1.5 s)."""
    max_intermediate_tries: int = 2
    """Intermediate releases tried at most before giving up."""
    max_ik_candidates: int = 60
    """IK checks spent at most on intermediate release candidates per try."""
    area_xy: tuple[tuple[float, float], ...] = (
        (0.45, -0.38), (0.33, -0.38), (0.57, -0.38), (0.45, 0.38), (0.33, 0.38), (0.57, 0.38), (0.33, 0.48), (0.45, 0.48)
    )
    """Candidate release spots of the reorientation area, tried in this order (beside the pile, reachable with
    the cup vertical, in the camera's view, away from the goal pad), world metres."""
    free_radius_m: float = 0.13
    """A spot is free when no obstacle point higher than 1 cm lies within this distance of it, metres."""
    upright_tolerance_deg: float = 15.0
    """A settled pose counts as standing on a given face when its up axis is within this angle of it, degrees."""
    contact_overshoot_m: float = 0.015
    """How far below the estimated top face a regrasp descent aims (it stops on contact), metres."""
    carry_attached_box: bool = True
    """Check the carried object (its bounding box attached to the TCP) for collisions while planning."""
    regrasp_attempts: int = 2
    """Looks and top-face suction attempts at the released target before the intermediate step fails."""
    pose_estimation: PoseEstimationConfig = field(default_factory=PoseEstimationConfig)
    """How the settled object's pose is estimated after an intermediate release."""

    def __post_init__(self):
        for key in ("approach_m", "retreat_m", "lift_m", "free_radius_m", "contact_overshoot_m"):
            check(0 < getattr(self, key) <= 0.5, key, f"must be in (0, 0.5] m, got {getattr(self, key)}")
        for key in ("release_clearance_m", "intermediate_clearance_m"):
            check(0 <= getattr(self, key) <= 0.1, key, f"must be in [0, 0.1] m, got {getattr(self, key)}")
        check(len(self.goal_yaw_offsets_deg) >= 1, "goal_yaw_offsets_deg", "must hold at least one offset")
        check(all(abs(v) < 15 for v in self.goal_yaw_offsets_deg), "goal_yaw_offsets_deg", "must lie within (-15, 15) deg")
        check(self.settle_steps >= 1, "settle_steps", "must be >= 1")
        check(self.max_intermediate_tries >= 0, "max_intermediate_tries", "must be >= 0")
        check(self.regrasp_attempts >= 1, "regrasp_attempts", "must be >= 1")
        check(self.max_ik_candidates >= 1, "max_ik_candidates", "must be >= 1")
        check(len(self.area_xy) >= 1, "area_xy", "must hold at least one spot")
        check(0 < self.upright_tolerance_deg < 90, "upright_tolerance_deg", "must be in (0, 90) deg")


@dataclass(frozen=True)
class PlaceOutcome:
    """What one place did."""

    status: str
    """'ok' (the task's success holds), or the failure: 'no_grasp' (the target is not held at the start),
    'goal_unreachable' (no direct plan, and no release is predicted to settle where a top-face regrasp
    reaches the goal, or no settle table was given), 'no_intermediate' (no release candidate or free spot
    had a plan, or the regrasped object still had no direct plan after ``max_intermediate_tries``),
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


@dataclass(frozen=True)
class SettleTable:
    """How one class settles on an empty table when released in each of the :data:`UP_DIRECTIONS`."""

    model_id: str
    up_directions: np.ndarray
    """(K, 3) model-frame directions pointing up at release (unit)."""
    settled_rotations: np.ndarray
    """(K, 3, 3) settled orientation (model -> world) for a release with yaw 0 (see :func:`release_rotation`)."""
    settled_offsets: np.ndarray
    """(K, 2) settled xy minus release xy, metres, for a release with yaw 0."""


@dataclass
class _Tally:
    grasp_in_object: np.ndarray
    """(4, 4) TCP pose in the target's model frame, as estimated when the current grasp was made."""
    sim_time_s: float = 0.0
    planning_time_s: float = 0.0

    def plan(self, result: PlanResult) -> PlanResult:
        self.planning_time_s += result.planning_time_s
        return result


# --------------------------------------------------------------------------- public entry point
def place(
    planner: SuctionMotionPlanner, *, config: PlaceConfig, grasp_in_object: np.ndarray, settle: SettleTable | None = None
) -> PlaceOutcome:
    """Reorient and place the held target at the task's goal pose; the arm ends at its observe pose.

    ``grasp_in_object``: (4, 4) TCP pose in the target's model frame, from the pose estimate made when
    the grasp was made (``GraspOutcome.tcp_in_object``); :func:`tcp_in_object` gives the oracle's.

    ``settle`` is the target class's table (:func:`settle_table`); without it the intermediate step is
    not tried. Obstacles are taken from a fresh top-camera frame (robot and target excluded).
    """
    task, tally = planner.base_env, _Tally(grasp_in_object=np.asarray(grasp_in_object, np.float64))
    if task.agent.attached() is not task.target:
        return _outcome(task, tally, "no_grasp", "the cup does not hold the target", False, 0)
    _set_scene_obstacles(planner)
    status, reason = _place_direct(planner, config, tally)
    tries = 0
    if status == "no_plan" and settle is None:
        status, reason = "goal_unreachable", reason + "; no settle table: intermediate step not tried"
    while status == "no_plan" and tries < config.max_intermediate_tries:
        status, reason, released = _intermediate(planner, config, settle, tally)
        tries += int(released)
        if status == "regrasped":
            _set_scene_obstacles(planner)
            status, reason = _place_direct(planner, config, tally)
    if status == "no_plan":
        status = "no_intermediate"
    _return_to_observe(planner, tally)
    if status == "placed":
        _wait_until_at_rest(planner, tally)
    return _outcome(task, tally, status, reason, tries > 0, tries)


def _wait_until_at_rest(planner: SuctionMotionPlanner, tally: _Tally, max_steps: int = 60) -> None:
    """Hold the arm until the released target rests (success is judged on a resting object), at most
    ``max_steps`` control steps (3 s)."""
    target = planner.base_env.target
    for _ in range(max_steps):
        if float(target.linear_velocity[0].norm()) < 0.01 and float(target.angular_velocity[0].norm()) < 0.1:
            return
        tally.sim_time_s += planner.hold(1).sim_time_s


def _outcome(task, tally: _Tally, status: str, reason: str, used_intermediate: bool, tries: int) -> PlaceOutcome:
    distance, angle = task.goal_error()
    if status == "placed":
        success = bool(task.evaluate()["success"][0])
        status, reason = ("ok", "") if success else ("placed_off_goal", f"goal error {distance:.3f} m, {angle:.1f} deg")
    return PlaceOutcome(status, reason, used_intermediate, tries, tally.sim_time_s, tally.planning_time_s, distance, angle)


# --------------------------------------------------------------------------- direct place
def goal_tcp_candidates(task, tcp_in_object: np.ndarray, config: PlaceConfig) -> list[np.ndarray]:
    """(4, 4) TCP world poses that put the held object at the goal (lifted by ``release_clearance_m``),
    one per yaw symmetry of the class and yaw offset, offsets 0 first."""
    goal_p, goal_q = task.goal_pose()
    order = CATALOGUE[task.model_ids[task.target_index]].yaw_symmetry
    base_yaw = Rotation.from_quat(goal_q, scalar_first=True).as_euler("xyz")[2]
    position = goal_p + [0.0, 0.0, config.release_clearance_m]
    poses = []
    for offset in config.goal_yaw_offsets_deg:
        for k in range(order):
            yaw = base_yaw + 2 * np.pi * k / order + np.deg2rad(offset)
            poses.append(_object_pose(position, Rotation.from_euler("z", yaw).as_matrix()) @ tcp_in_object)
    return poses


def _place_direct(planner: SuctionMotionPlanner, config: PlaceConfig, tally: _Tally) -> tuple[str, str]:
    """Plan and execute the place from the current grasp; 'no_plan' when no goal candidate has one."""
    task = planner.base_env
    reasons = []
    for tcp_goal in goal_tcp_candidates(task, tally.grasp_in_object, config):
        plans = _plan_release(planner, tcp_goal, config, tally)
        if isinstance(plans, str):
            reasons.append(plans)
            continue
        return _execute_release(planner, plans, config, tally, final="placed")
    return "no_plan", "direct place: " + ", ".join(sorted(set(reasons)))


def _plan_release(planner: SuctionMotionPlanner, tcp_release: np.ndarray, config: PlaceConfig, tally: _Tally):
    """(approach, descent) plans to ``tcp_release`` (4, 4): RRTConnect to ``approach_m`` above it, then a
    straight descent planned from the approach's last waypoint; or the failing step's status (str)."""
    above = tcp_release.copy()
    above[2, 3] += config.approach_m
    approach = tally.plan(_plan_carrying(planner, above, config, tally))
    if not approach.ok:
        return approach.status
    descent = tally.plan(planner.plan_straight(pose_world=_pose7(tcp_release), start_qpos=approach.trajectory[-1]))
    return (approach, descent) if descent.ok else "no_descent"


def _execute_release(planner, plans, config: PlaceConfig, tally: _Tally, final: str) -> tuple[str, str]:
    """Execute the (approach, descent) ``plans``, release the object, let it settle and retreat."""
    for plan in plans:
        tally.sim_time_s += planner.execute(plan).sim_time_s
    if planner.base_env.agent.attached() is None:
        return "dropped", "the object fell from the cup before the release"
    planner.base_env.agent.release()
    tally.sim_time_s += planner.hold(config.settle_steps).sim_time_s
    _retreat(planner, config, tally)
    return final, ""


def _retreat(planner: SuctionMotionPlanner, config: PlaceConfig, tally: _Tally) -> None:
    """Back the cup off along its axis, then lift it; a missing straight plan skips that segment."""
    tcp = _tcp_pose(planner.base_env)
    back = tcp.copy()
    back[:3, 3] -= config.retreat_m * tcp[:3, 2]
    up = back.copy()
    up[2, 3] += config.lift_m
    for pose in (back, up):
        plan = tally.plan(planner.plan_straight(pose_world=_pose7(pose)))
        if plan.ok:
            tally.sim_time_s += planner.execute(plan).sim_time_s


def _return_to_observe(planner: SuctionMotionPlanner, tally: _Tally) -> None:
    observe = planner.base_env.agent.keyframes["observe"].qpos
    plan = tally.plan(planner.plan_to_qpos(qpos=observe, avoid_obstacles=False))
    if plan.ok:
        tally.sim_time_s += planner.execute(plan).sim_time_s


# --------------------------------------------------------------------------- planning with the carried object
def _plan_carrying(planner: SuctionMotionPlanner, tcp_goal: np.ndarray, config: PlaceConfig, tally: _Tally) -> PlanResult:
    """RRTConnect to a TCP world pose around the obstacle cloud, with the held object's bounding box
    attached to the TCP in the collision checks (``carry_attached_box``)."""
    carry = config.carry_attached_box and planner.base_env.agent.attached() is not None
    if carry:
        planner.carry_box(*_attached_box(planner.base_env, tally.grasp_in_object))
    else:
        planner.carry_box(None)
    return planner.plan_to_pose(pose_world=_pose7(tcp_goal))


def _attached_box(task, grasp_in_object: np.ndarray, shrink_m: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """(3,) size, metres, and (4, 4) pose in the TCP frame of the held object's bounding box, shrunk by
    ``shrink_m`` per side so that the face under the cup does not count as touching the cup."""
    lo, hi = bbox_min_max(task.model_ids[task.target_index], task._asset_set)
    centre = np.eye(4)
    centre[:3, 3] = (lo + hi) / 2
    box_in_tcp = np.linalg.inv(grasp_in_object) @ centre
    return np.maximum(hi - lo - 2 * shrink_m, 0.005), box_in_tcp


def _set_scene_obstacles(planner: SuctionMotionPlanner) -> None:
    """Obstacles from a fresh top-camera frame, without the robot's links and the target."""
    task = planner.base_env
    frame = CameraFrame.from_observation(task.get_obs())
    planner.set_obstacles(obstacle_points(frame, task.robot_seg_ids + [_seg_id(task.target)]))


# --------------------------------------------------------------------------- intermediate step
def _intermediate(planner: SuctionMotionPlanner, config: PlaceConfig, settle: SettleTable, tally: _Tally) -> tuple[str, str, bool]:
    """Release the held target at the best intermediate candidate and regrasp it.

    Returns (status, reason, released): 'regrasped' on success; 'goal_unreachable' when no release is
    predicted to settle where a top-face regrasp reaches the goal; 'no_intermediate' when none has a plan.
    """
    task = planner.base_env
    grasp = tally.grasp_in_object
    spots = free_spots(planner, config)
    if not spots:
        return "no_intermediate", "no free spot in the reorientation area", False
    useful = [k for k in useful_releases(settle, held_face_normal=-grasp[:3, 2], config=config)
              if _goal_reachable_after(planner, settle.settled_rotations[k], config, tally)]
    if not useful:
        return "goal_unreachable", "no direct plan, and no release settles where a regrasp reaches the goal", False
    for release_pose in _ranked_releases(task, planner, grasp, settle, useful, spots, config, tally):
        plans = _plan_release(planner, release_pose @ grasp, config, tally)
        if isinstance(plans, str):
            continue
        status, reason = _execute_release(planner, plans, config, tally, final="released")
        if status != "released":
            return status, reason, True
        for _ in range(config.regrasp_attempts):
            _return_to_observe(planner, tally)  # the arm out of the camera's view before each look
            status, reason = _regrasp(planner, config, tally)
            if status not in ("regrasp_failed", "pose_estimation_failed"):
                break
        return status, reason, True
    return "no_intermediate", "no intermediate release candidate had a plan", False


def _goal_reachable_after(planner, settled_rotation: np.ndarray, config: PlaceConfig, tally: _Tally) -> bool:
    """Whether IK reaches some goal TCP pose from the top-face grasp of an object settled in ``settled_rotation``."""
    task = planner.base_env
    settled = _object_pose(np.zeros(3), settled_rotation)
    grasp = np.linalg.inv(settled) @ top_face_tcp(task, settled)
    return any(_ik_ok(planner, tcp, tally) for tcp in goal_tcp_candidates(task, grasp, config))


def _ranked_releases(task, planner, grasp, settle: SettleTable, useful: list[int], spots, config: PlaceConfig, tally: _Tally):
    """Yield (4, 4) object release poses, most promising first, whose TCP pose passes IK.

    The ``useful`` releases (indices into ``settle``) are ranked upright-settling first, then by how little
    they turn the object from its current orientation; each is tried at every free spot and a few yaws.
    """
    lo, hi = bbox_min_max(task.model_ids[task.target_index], task._asset_set)
    current_up = (_tcp_pose(task)[:3, :3] @ grasp[:3, :3].T)[2]  # world +z in the model frame, now
    useful = sorted(useful, key=lambda k: (not _stands(settle.settled_rotations[k], config), -float(settle.up_directions[k] @ current_up)))
    budget = config.max_ik_candidates
    for k in useful:
        for xy in spots:
            for yaw in _release_yaws(settle.up_directions[k], grasp, xy):
                rotation = Rotation.from_euler("z", yaw).as_matrix() @ release_rotation(settle.up_directions[k])
                position = np.array([*xy, config.intermediate_clearance_m - _lowest(rotation, lo, hi)])
                pose = _object_pose(position, rotation)
                if budget <= 0:
                    return
                budget -= 1
                if _ik_ok(planner, pose @ grasp, tally):
                    yield pose


def useful_releases(settle: SettleTable, *, held_face_normal: np.ndarray, config: PlaceConfig) -> list[int]:
    """Indices of releases whose predicted settled pose offers a new top face to regrasp from which the
    goal is reachable: not the base (the cup would point up at the goal) and not the face held now.

    ``held_face_normal`` (3,) is the outward normal of the held face in the model frame.
    """
    cos_tol = np.cos(np.deg2rad(config.upright_tolerance_deg))
    keep = []
    for k, rotation in enumerate(settle.settled_rotations):
        up_model = rotation[2]  # world +z in the model frame after settling
        on_base_top = up_model[2] <= -cos_tol
        same_face = float(up_model @ held_face_normal) >= cos_tol
        if not on_base_top and not same_face:
            keep.append(k)
    return keep


def _release_yaws(up_model: np.ndarray, grasp: np.ndarray, xy) -> list[float]:
    """Yaws of a release (radians) that point the cup's horizontal part away from the robot base, and
    quarter turns around that (the arm reaches most easily outwards)."""
    cup_axis = release_rotation(up_model) @ grasp[:3, 2]
    outward = np.arctan2(xy[1], xy[0])
    base = outward - np.arctan2(cup_axis[1], cup_axis[0]) if np.hypot(*cup_axis[:2]) > 0.2 else 0.0
    return [base + d for d in (0.0, np.pi / 4, -np.pi / 4, np.pi / 2, -np.pi / 2)]


def _stands(rotation: np.ndarray, config: PlaceConfig) -> bool:
    """Whether a settled (3, 3) orientation stands the object on its base (model +z up)."""
    return rotation[2, 2] >= np.cos(np.deg2rad(config.upright_tolerance_deg))


def free_spots(planner: SuctionMotionPlanner, config: PlaceConfig) -> list[tuple[float, float]]:
    """Spots of ``area_xy`` with no obstacle point above 1 cm within ``free_radius_m`` (world metres)."""
    cloud = np.asarray(planner.all_collision_pts) + np.asarray(ROBOT_BASE_XYZ) if planner.use_point_cloud else np.zeros((0, 3))
    tall = cloud[cloud[:, 2] > 0.01]
    return [xy for xy in config.area_xy if not np.any(np.linalg.norm(tall[:, :2] - np.asarray(xy), axis=1) < config.free_radius_m)]


def _regrasp(planner: SuctionMotionPlanner, config: PlaceConfig, tally: _Tally) -> tuple[str, str]:
    """Estimate the settled target's pose from a fresh frame and suction its top face, cup vertical."""
    task = planner.base_env
    estimate = _estimate_target(task, config)
    if not estimate.ok:
        return "pose_estimation_failed", estimate.reason
    tcp = top_face_tcp(task, estimate.matrix)
    top, quat = tcp[:3, 3], _pose7(tcp)[3:]
    _set_scene_obstacles(planner)
    plan = tally.plan(planner.plan_to_pose(pose_world=np.concatenate([top + [0, 0, config.approach_m], quat])))
    if not plan.ok:
        return "regrasp_failed", f"approach: {plan.reason}"
    tally.sim_time_s += planner.execute(plan).sim_time_s
    descend = tally.plan(planner.plan_straight(pose_world=np.concatenate([top - [0, 0, config.contact_overshoot_m], quat])))
    if not descend.ok:
        return "regrasp_failed", f"descend: {descend.reason}"
    if not _descend_until_contact(planner, descend.trajectory, tally):
        return "regrasp_failed", "the cup did not touch the target"
    if task.agent.activate([task.target]) is not task.target:
        return "regrasp_failed", "the cup did not seal on the target"
    tally.grasp_in_object = np.linalg.inv(estimate.matrix) @ _tcp_pose(task)
    lift = tally.plan(planner.plan_straight(pose_world=np.concatenate([top + [0, 0, config.lift_m], quat])))
    if lift.ok:
        tally.sim_time_s += planner.execute(lift).sim_time_s
    if task.agent.attached() is not task.target:
        return "dropped", "the target fell from the cup during the regrasp lift"
    return "regrasped", ""


def _descend_until_contact(planner: SuctionMotionPlanner, trajectory: np.ndarray, tally: _Tally) -> bool:
    """Follow ``trajectory`` (T, 7) one control step at a time until the cup touches the target."""
    task = planner.base_env
    for qpos in trajectory:
        planner.step(qpos)
        tally.sim_time_s += task.control_timestep
        if task.agent.is_contacting(task.target):
            planner.step(qpos)  # one more step: activate reads the contacts of the last physics step
            tally.sim_time_s += task.control_timestep
            return True
    return False


def _estimate_target(task, config: PlaceConfig):
    frame = CameraFrame.from_observation(task.get_obs())
    true_pose = pose_matrix(task.target.pose.p[0].numpy(), task.target.pose.q[0].numpy())
    return target_pose(
        config.pose_estimation, frame, _seg_id(task.target), task.model_ids[task.target_index], task._asset_set, true_pose
    )


def top_face_tcp(task, object_pose: np.ndarray) -> np.ndarray:
    """(4, 4) TCP world pose suctioning the target's upward bounding-box face at its centre, cup down and
    turned with the object's yaw, for the target in ``object_pose`` (4, 4)."""
    lo, hi = bbox_min_max(task.model_ids[task.target_index], task._asset_set)
    axis = int(np.argmax(np.abs(object_pose[2, :3])))
    centre = (lo + hi) / 2
    centre[axis] = hi[axis] if object_pose[2, axis] > 0 else lo[axis]
    other = (axis + 1) % 3  # an in-plane axis of the face sets the cup's yaw
    yaw = np.arctan2(object_pose[1, other], object_pose[0, other])
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2  # the face's centre is symmetric: keep the wrist near neutral
    tcp = np.eye(4)
    tcp[:3, :3] = Rotation.from_quat(cup_down_quat(yaw), scalar_first=True).as_matrix()
    tcp[:3, 3] = object_pose[:3, :3] @ centre + object_pose[:3, 3]
    return tcp


# --------------------------------------------------------------------------- settle table (cached)
def release_rotation(up_model: np.ndarray) -> np.ndarray:
    """(3, 3) model -> world rotation at yaw 0 that turns the model direction ``up_model`` (3,) to world +z."""
    up = np.asarray(up_model, np.float64) / np.linalg.norm(up_model)
    rotation, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [up])
    return rotation.as_matrix()


def build_settle_table(env, model_id: str, clearance_m: float, max_steps: int = 500) -> SettleTable:
    """Simulate releases of ``model_id`` in every :data:`UP_DIRECTIONS` orientation on ``env``'s empty table.

    Resets ``env`` (an ``AERClutter-v1`` env) to a scene holding only that object; each release puts its
    lowest point ``clearance_m`` above the table at (0.5, 0), at rest, and steps physics until it rests
    (at most ``max_steps`` physics steps).
    """
    task = env.unwrapped
    lo, hi = bbox_min_max(model_id, task.config.asset_set)
    env.reset(options={"scene": _lone_scene(model_id, task.config.asset_set, -lo[2])})
    obj, start_xy = task.objects[0], np.array([0.5, 0.0])
    rotations, offsets = [], []
    for up in UP_DIRECTIONS:
        rotation = release_rotation(np.array(up))
        position = np.array([*start_xy, clearance_m - _lowest(rotation, lo, hi)])
        _set_actor_pose(obj, position, rotation)
        for step in range(max_steps):
            task.scene.step()
            if step % 5 == 4 and _at_rest(obj):
                break
        pose = pose_matrix(obj.pose.p[0].numpy(), obj.pose.q[0].numpy())
        rotations.append(pose[:3, :3])
        offsets.append(pose[:2, 3] - start_xy)
    return SettleTable(model_id, np.array(UP_DIRECTIONS), np.array(rotations), np.array(offsets))


def settle_table(model_id: str, asset_set: str, clearance_m: float, env=None) -> SettleTable:
    """The cached :class:`SettleTable` of a class; built on ``env`` when given (it is reset), else in a
    fresh subprocess (the caller's episode is never disturbed). Cached in ``cache_dir()/settle_<hash>.json``."""
    path = _settle_cache_path(model_id, asset_set, clearance_m)
    if not path.is_file():
        if env is not None:
            _write_settle_table(build_settle_table(env, model_id, clearance_m), path)
        else:
            args = [sys.executable, "-m", "aer.skills.place", model_id, asset_set, repr(clearance_m)]
            subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
    data = json.loads(path.read_text())
    return SettleTable(
        data["model_id"], np.array(data["up_directions"]), np.array(data["settled_rotations"]), np.array(data["settled_offsets"])
    )


def _write_settle_table(table: SettleTable, path: Path) -> None:
    data = {
        "model_id": table.model_id,
        "up_directions": table.up_directions.tolist(),
        "settled_rotations": table.settled_rotations.tolist(),
        "settled_offsets": table.settled_offsets.tolist(),
    }
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data))
    tmp.replace(path)


def _settle_cache_path(model_id: str, asset_set: str, clearance_m: float) -> Path:
    key = f"settle-v1|{model_id}|{asset_set}|{clearance_m:.4f}|{UP_DIRECTIONS}"
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"settle_{hashlib.sha256(key.encode()).hexdigest()[:16]}.json"


def _lone_scene(model_id: str, asset_set: str, z: float) -> dict:
    return {
        "format": "ae-reorient-scene",
        "version": 1,
        "asset_set": asset_set,
        "seed": None,
        "objects": [{"model_id": model_id, "pose": [0.5, 0.0, float(z), 1.0, 0.0, 0.0, 0.0]}],
        "target_index": 0,
        "goal": {"xy": [0.30, -0.56], "yaw": 0.0},
    }


# --------------------------------------------------------------------------- small helpers
def tcp_in_object(task) -> np.ndarray:
    """(4, 4) TCP pose in the target's model frame (the grasp), metres, from the simulator's true pose:
    the oracle (tests, ablations); the pipeline passes the estimate made at grasp time instead."""
    target = pose_matrix(task.target.pose.p[0].numpy(), task.target.pose.q[0].numpy())
    return np.linalg.inv(target) @ _tcp_pose(task)


def _tcp_pose(task) -> np.ndarray:
    tcp = task.agent.tcp.pose
    return pose_matrix(tcp.p[0].numpy(), tcp.q[0].numpy())


def _object_pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation, position
    return pose


def _pose7(matrix: np.ndarray) -> np.ndarray:
    quat = Rotation.from_matrix(matrix[:3, :3]).as_quat(scalar_first=True)
    return np.concatenate([matrix[:3, 3], quat])


def _lowest(rotation: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Lowest z of the bounding box (corners ``lo``/``hi``, model frame) turned by ``rotation``, metres."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return float((corners @ rotation.T)[:, 2].min())


def _ik_ok(planner: SuctionMotionPlanner, tcp_pose: np.ndarray, tally: _Tally) -> bool:
    start = time.perf_counter()
    ok = planner.reachable(pose_world=_pose7(tcp_pose))
    tally.planning_time_s += time.perf_counter() - start
    return ok



def _seg_id(actor) -> int:
    return int(actor._objs[0].per_scene_id)


def _set_actor_pose(actor, position: np.ndarray, rotation: np.ndarray) -> None:
    import torch
    from mani_skill.utils.structs import Pose

    quat = Rotation.from_matrix(rotation).as_quat(scalar_first=True)
    actor.set_pose(Pose.create_from_pq(p=torch.tensor(position, dtype=torch.float32), q=torch.tensor(quat, dtype=torch.float32)))
    actor.set_linear_velocity(torch.zeros(3))
    actor.set_angular_velocity(torch.zeros(3))


def _at_rest(actor) -> bool:
    return float(np.linalg.norm(actor.linear_velocity[0])) < 1e-2 and float(np.linalg.norm(actor.angular_velocity[0])) < 0.1


if __name__ == "__main__":  # builds one settle table in a fresh process: python -m aer.skills.place MODEL_ID ASSET_SET CLEARANCE
    import gymnasium as gym

    import aer_tasks.envs  # noqa: F401  (registers the task)

    model, assets, clearance = sys.argv[1], sys.argv[2], float(sys.argv[3])
    env = gym.make(aer_tasks.envs.TASK_ID, asset_set=assets)
    settle_table(model, assets, clearance, env=env)
    env.close()
