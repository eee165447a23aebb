"""The place primitive's intermediate step, for a goal the current grasp cannot reach: release the object
in a chosen orientation on a free spot of the reorientation area, let it settle, estimate its new pose from
a fresh camera frame, and pick it again with :func:`aer.skills.grasp.grasp` (flat, upward patches first:
its top face).

The release is chosen from what is known before acting: the class's :class:`~aer.skills.settle.SettleTable`
(how each release orientation settles) and IK feasibility of the release and of a goal place from a
top-face regrasp, the one the grasp skill's ranking predicts.

Frames: world metres, table top z = 0; poses are (4, 4) float64 homogeneous matrices.
"""

from __future__ import annotations

import time
from collections import Counter
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from aer.skills.grasp import drop_detail, grasp
from aer.skills.motion import cup_down_quat
from aer.skills.place_config import PlaceConfig, RegraspSettings
from aer.skills.place_motions import (
    PlaceTally,
    execute_release,
    goal_reachable,
    ik_ok,
    plan_release,
    return_to_observe,
    seg_id,
    tcp_pose,
)
from aer.skills.second_look import settle_estimate
from aer.skills.settle import SettleTable, lowest_z, release_rotation, settle_table
from aer.vision.heightmap import CameraFrame
from aer.vision.pose_estimation import target_pose
from aer_tasks import layout
from aer_tasks.layout import ROBOT_BASE_XYZ
from aer_tasks.objects import bbox_min_max
from aer_tasks.poses import pose_from_rotation, quat_to_rotation, sim_pose_matrix, yaw_rotation

if TYPE_CHECKING:
    from aer.skills.motion import SuctionArm


def intermediate(planner: SuctionArm, config: PlaceConfig, settle: SettleTable, tally: PlaceTally,
                 regrasp: RegraspSettings) -> tuple[str, str, bool]:
    """Release the held target at the best intermediate candidate and regrasp it: the candidates released
    ``intermediate_clearance_m`` above the table (``settle``), then, while none was released, those of each
    of ``higher_release_clearances_m`` (their own settle tables).

    Returns (status, reason, released): 'regrasped' on success; 'goal_unreachable' when no release is
    predicted to settle where a top-face regrasp reaches the goal; 'no_intermediate' when none has a plan.
    """
    task = planner.base_env
    tcp_in_object = tally.tcp_in_object
    spots = free_spots(planner, config)
    if not spots:
        return "no_intermediate", "no free spot in the reorientation area", False
    reasons, any_useful = Counter(), False
    for clearance, table in _release_heights(task, config, settle):
        useful = [k for k in useful_releases(table, held_face_normal=-tcp_in_object[:3, 2], config=config)
                  if _goal_reachable_after(planner, table.settled_rotations[k], config, tally)]
        any_useful = any_useful or bool(useful)
        for release_pose in _ranked_releases(task, planner, tcp_in_object, table, useful, spots, clearance, config, tally):
            plans = plan_release(planner, release_pose @ tcp_in_object, config, tally)
            if isinstance(plans, str):
                reasons[plans] += 1
                continue
            status, reason = execute_release(planner, plans, config, tally, final="released")
            if status == "blocked":
                reasons["blocked"] += 1
                continue
            if status != "released":
                return status, reason, True
            for _ in range(config.regrasp_attempts):
                return_to_observe(planner, tally)  # the arm out of the camera's view before each look
                status, reason = _regrasp(planner, config, regrasp, tally)
                if status not in ("regrasp_failed", "pose_estimation_failed"):
                    break
            return status, reason, True
    if not any_useful:
        return "goal_unreachable", "no direct plan, and no release settles where a regrasp reaches the goal", False
    tried = ", ".join(f"{n} {r}" for r, n in reasons.most_common()) or "none passed IK"
    heights = ", ".join(f"{c * 100:g}" for c in (config.intermediate_clearance_m, *config.higher_release_clearances_m))
    return "no_intermediate", f"no intermediate release candidate had a plan ({len(spots)} spots, released {heights} cm high; {tried})", False


def _release_heights(task, config: PlaceConfig, settle: SettleTable):
    """Yield (clearance, metres; the class's settle table for it): ``intermediate_clearance_m`` with ``settle``,
    then each of ``higher_release_clearances_m`` (tables read, or built in a fresh process, when reached)."""
    yield config.intermediate_clearance_m, settle
    for clearance in config.higher_release_clearances_m:
        yield clearance, settle_table(settle.model_id, task._asset_set, clearance)


def _goal_reachable_after(planner, settled_rotation: np.ndarray, config: PlaceConfig, tally: PlaceTally) -> bool:
    """Whether the goal is reachable (:func:`~aer.skills.place_motions.goal_reachable`) from the top-face grasp
    of an object settled in ``settled_rotation`` (3, 3); the wall time counts as planning."""
    start, settled = time.perf_counter(), pose_from_rotation(np.zeros(3), settled_rotation)
    reachable = goal_reachable(planner, np.linalg.inv(settled) @ top_face_tcp(planner.base_env, settled), config)
    tally.planning_time_s += time.perf_counter() - start
    return reachable


def _ranked_releases(task, planner, tcp_in_object, settle: SettleTable, useful: list[int], spots, clearance_m: float, config: PlaceConfig,
                     tally: PlaceTally):
    """Yield (4, 4) object release poses, most promising first, whose TCP pose passes IK, the object's lowest
    point ``clearance_m`` above the table (as in ``settle``), at most ``max_ik_candidates`` checked.

    The ``useful`` releases (indices into ``settle``) are ranked upright-settling first, then by how little
    they turn the object from its current orientation; each is tried at every free spot and a few yaws.
    """
    lo, hi = bbox_min_max(task.model_ids[task.target_index], task._asset_set)
    current_up = (tcp_pose(task)[:3, :3] @ tcp_in_object[:3, :3].T)[2]  # world +z in the model frame, now
    useful = sorted(useful, key=lambda k: (not _stands(settle.settled_rotations[k], config), -float(settle.up_directions[k] @ current_up)))
    budget = config.max_ik_candidates
    for k in useful:
        for xy in spots:
            for yaw in _release_yaws(settle.up_directions[k], tcp_in_object, xy):
                rotation = yaw_rotation(yaw) @ release_rotation(settle.up_directions[k])
                position = np.array([*xy, clearance_m - lowest_z(rotation, lo, hi)])
                pose = pose_from_rotation(position, rotation)
                if budget <= 0:
                    return
                budget -= 1
                if ik_ok(planner, pose @ tcp_in_object, tcp_in_object, tally):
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


def _release_yaws(up_model: np.ndarray, tcp_in_object: np.ndarray, xy) -> list[float]:
    """Yaws of a release (radians) that point the cup's horizontal part away from the robot base, and
    quarter turns around that (the arm reaches most easily outwards)."""
    cup_axis = release_rotation(up_model) @ tcp_in_object[:3, 2]
    outward = np.arctan2(xy[1], xy[0])
    base = outward - np.arctan2(cup_axis[1], cup_axis[0]) if np.hypot(*cup_axis[:2]) > 0.2 else 0.0
    return [base + d for d in (0.0, np.pi / 4, -np.pi / 4, np.pi / 2, -np.pi / 2)]


def _stands(rotation: np.ndarray, config: PlaceConfig) -> bool:
    """Whether a settled (3, 3) orientation stands the object on its base (model +z up)."""
    return rotation[2, 2] >= np.cos(np.deg2rad(config.upright_tolerance_deg))


def free_spots(planner: SuctionArm, config: PlaceConfig) -> list[tuple[float, float]]:
    """The free release spots of the table now for the target (:func:`free_spots_in` of the planner's
    obstacle cloud, with the target's ``spot_radius_m``)."""
    task = planner.base_env
    radius = config.spot_radius_m(task.model_ids[task.target_index], task._asset_set)
    return free_spots_in(planner.obstacle_cloud_world(), task.goal_pose()[0][:2], config, radius)


def free_spots_in(cloud_world: np.ndarray, goal_xy: np.ndarray, config: PlaceConfig, radius_m: float) -> list[tuple[float, float]]:
    """Release spots (x, y), world metres, best first: points of a ``spot_step_m`` grid over the table the
    camera sees (``radius_m`` inside its edges, so that the camera sees the released object), within
    ``spot_reach_m`` of the robot base and ``goal_clearance_m`` or more from the goal, with no point of
    ``cloud_world`` (N, 3) higher than 1 cm within ``radius_m``. Ranked nearest the goal first (the
    shortest carry after the regrasp), at most ``max_spots``, each ``spot_spacing_m`` from those before."""
    (x0, x1), (y0, y1) = layout.CAMERA_VIEW_BOUNDS + np.array([[1.0, -1.0]]) * radius_m
    xs, ys = np.arange(x0, x1 + 1e-9, config.spot_step_m), np.arange(y0, y1 + 1e-9, config.spot_step_m)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    reach = np.linalg.norm(grid - np.asarray(ROBOT_BASE_XYZ[:2]), axis=1)
    to_goal = np.linalg.norm(grid - np.asarray(goal_xy)[:2], axis=1)
    usable = (reach >= config.spot_reach_m[0]) & (reach <= config.spot_reach_m[1]) & (to_goal >= config.goal_clearance_m)
    tall = np.asarray(cloud_world).reshape(-1, 3)
    tall = tall[tall[:, 2] > 0.01, :2]
    if len(tall):
        usable &= np.isinf(cKDTree(tall).query(grid, distance_upper_bound=radius_m)[0])
    kept: list[np.ndarray] = []
    for xy in grid[usable][np.argsort(to_goal[usable], kind="stable")]:
        if len(kept) == config.max_spots:
            break
        if all(np.linalg.norm(xy - k) >= config.spot_spacing_m for k in kept):
            kept.append(xy)
    return [(float(x), float(y)) for x, y in kept]


def _regrasp(planner: SuctionArm, config: PlaceConfig, regrasp: RegraspSettings, tally: PlaceTally) -> tuple[str, str]:
    """Estimate the settled target's pose from a fresh frame and pick it with :func:`aer.skills.grasp.grasp`
    (``regrasp.grasp``, the episode's grasp: its flattest, most upward patch first, several seal attempts); an estimate in doubt
    is settled by a second look, any other checked after the lift (:func:`aer.skills.second_look.settle_estimate`). Each candidate's cup turns from
    which the goal is reachable (:func:`goal_reachable`) go first: the turn the arm reached first left a
    drill with no IK at any goal pose."""
    task = planner.base_env
    frame = CameraFrame.capture(task)
    model_id, target_id = task.model_ids[task.target_index], seg_id(task.target)
    estimate = target_pose(regrasp.pose_estimation, frame, target_id, model_id, task._asset_set, sim_pose_matrix(task.target.pose))
    if not estimate.ok:
        return "pose_estimation_failed", estimate.reason
    outcome = grasp(
        planner, frame=frame, target_id=target_id, target_index=task.target_index, config=regrasp.grasp,
        rng=np.random.default_rng(0), object_pose=estimate.matrix, prefer_grasp=lambda grasp_in_object: goal_reachable(planner, grasp_in_object, config),
    )
    if outcome.ok:
        outcome, _ = settle_estimate(planner, outcome, estimate, target_id=target_id, asset_set=task._asset_set, pose_config=regrasp.pose_estimation,
                                config=regrasp.second_look)
    tally.sim_time_s += outcome.sim_time_s
    tally.planning_time_s += outcome.planning_time_s
    if outcome.status == "dropped":
        return "dropped", f"the target fell from the cup during the regrasp lift: {drop_detail(task)}"
    if not outcome.ok:
        return "regrasp_failed", f"{outcome.status}: {outcome.reason}"
    if task.agent.attached() is None:
        return "dropped", f"the target fell from the cup while turned for a second look: {drop_detail(task)}"
    tally.tcp_in_object = outcome.tcp_in_object
    return "regrasped", ""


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
    tcp[:3, :3] = quat_to_rotation(cup_down_quat(yaw))
    tcp[:3, 3] = object_pose[:3, :3] @ centre + object_pose[:3, 3]
    return tcp
