"""The arm motions of the place primitive, shared by the direct place and the intermediate step: plan to a
release pose carrying the held object, descend, let go, retreat, and go back to observe; with the tally of
robot time and planning time they cost.

Frames: world metres, table top z = 0; poses are (4, 4) float64 homogeneous matrices. The TCP's +z is the
cup axis, pointing out of the cup. ``tcp_in_object`` is the (4, 4) TCP pose in the held object's model
frame (the grasp).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from aer.skills.grasp import drop_detail, object_labels
from aer.skills.place_config import PlaceConfig
from aer.vision.heightmap import CameraFrame, obstacle_points
from aer_tasks.layout import ROBOT_BASE_XYZ
from aer_tasks.objects import bbox_min_max, model_mesh, yaw_symmetry
from aer_tasks.poses import pose7, pose_from_rotation, quat_yaw, sim_pose_matrix, yaw_rotation

if TYPE_CHECKING:
    from aer.skills.motion import PlanResult, SuctionArm


@dataclass
class PlaceTally:
    """What one place has cost so far, and the grasp it currently holds the target by."""

    tcp_in_object: np.ndarray
    """(4, 4) TCP pose in the target's model frame, as estimated when the current grasp was made."""
    sim_time_s: float = 0.0
    """Simulated robot execution time, seconds."""
    planning_time_s: float = 0.0
    """Wall time spent planning (IK included), seconds."""
    released_at: np.ndarray | None = None
    """(4, 4) world pose of the target where the cup last let it go, as the grasp estimate puts it (None
    before a release): an obstacle for the way back, even where the arm hides it from the camera."""

    def plan(self, result: PlanResult) -> PlanResult:
        """Count ``result``'s planning time; return it."""
        self.planning_time_s += result.planning_time_s
        return result


def goal_tcp_candidates(task, tcp_in_object: np.ndarray, config: PlaceConfig) -> list[np.ndarray]:
    """(4, 4) TCP world poses that put the held object at the goal (lifted by ``release_clearance_m``),
    one per yaw symmetry of the class and yaw offset: the symmetry whose cup points most away from the
    robot first (:func:`_outward`), each with its offsets in ``goal_yaw_offsets_deg``'s order. A cup
    pointing back at the robot leaves the arm folded at its joint limits, where it can neither back off
    nor lift straight after the release."""
    goal_p, goal_q = task.goal_pose()
    order = yaw_symmetry(task.model_ids[task.target_index], task._asset_set)
    base_yaw = quat_yaw(goal_q)
    position = goal_p + [0.0, 0.0, config.release_clearance_m]
    per_turn = [[pose_from_rotation(position, yaw_rotation(base_yaw + 2 * np.pi * k / order + np.deg2rad(offset))) @ tcp_in_object
                 for offset in config.goal_yaw_offsets_deg] for k in range(order)]
    per_turn.sort(key=lambda poses: -round(_outward(poses[0]), 1))
    return [pose for poses in per_turn for pose in poses]


def _outward(tcp_pose_world: np.ndarray) -> float:
    """How much the cup axis of a (4, 4) TCP pose points away from the robot base and down: the axis's
    horizontal part along the base-to-TCP direction minus its z, in [-2, 2] (cup down: 1)."""
    axis, xy = tcp_pose_world[:3, 2], tcp_pose_world[:2, 3] - np.asarray(ROBOT_BASE_XYZ[:2])
    return float(axis[:2] @ (xy / (np.linalg.norm(xy) + 1e-9)) - axis[2])


def plan_release(planner: SuctionArm, tcp_release: np.ndarray, config: PlaceConfig, tally: PlaceTally):
    """(approach, descent) plans to ``tcp_release`` (4, 4): RRTConnect to ``approach_m`` above it, then a
    straight descent planned from the approach's last waypoint; or the failing step's status (str)."""
    above = tcp_release.copy()
    above[2, 3] += config.approach_m
    approach = tally.plan(plan_carrying(planner, above, config, tally))
    if not approach.ok:
        return approach.status
    descent = tally.plan(planner.plan_straight(pose_world=pose7(tcp_release), start_qpos=approach.trajectory[-1], avoid_obstacles=True))
    return (approach, descent) if descent.ok else "no_descent"


def execute_release(planner, plans, config: PlaceConfig, tally: PlaceTally, final: str) -> tuple[str, str]:
    """Execute the (approach, descent) ``plans``, release the object, let it settle and retreat; returns
    (``final``, ''), ('dropped', reason) when the object fell before the release, or ('blocked', reason)
    when the arm stopped more than ``release_reach_m`` short of the release pose (a link on another
    object) or the held object met something other than the table on its way down: the cup then lifts
    ``approach_m`` back up, still holding the object. The descent stops where the held object first touches
    anything (a wrist force sensor's cue): the table, and it is released there (an estimate that puts the
    object's lowest point higher than it is would otherwise press it into the table, out of the compliant
    hold); another object, and pressing on would tilt it in the cup: a cracker box let down beside a lying
    pitcher that its shrunken collision box (:func:`carried_box`) missed was released 10 deg tilted against
    it and fell over."""
    task = planner.base_env
    approach, descent = plans
    tally.sim_time_s += planner.execute(approach).sim_time_s
    fell_in = "on the way above the release" if task.agent.attached() is None else None
    met: dict[str, str] = {}  # what the held object first touched on its way down
    labels = {**object_labels(task), "table": "table"}  # the table and pile objects, the robot's links left out

    def meets() -> bool:  # every control step of the descent
        met.update((name, labels[name]) for name in task.agent.held_contacts() if name in labels)
        return bool(met)

    touched = planner.execute(descent, stop_when=meets)
    tally.sim_time_s += touched.sim_time_s
    if fell_in is None and task.agent.attached() is None:
        fell_in = "in the descent to the release"
    if fell_in is not None:
        return "dropped", f"the object fell from the cup {fell_in}: {drop_detail(task)}"
    if met and "table" not in met:
        _back_up(planner, config, tally)
        return "blocked", f"the held object met {', '.join(sorted(met.values()))} on its way down"
    short = float(np.linalg.norm(tcp_pose(task)[:3, 3] - planner.tcp_position_world(descent.trajectory[-1])))
    if short > config.release_reach_m and not touched.stopped:
        _back_up(planner, config, tally)
        return "blocked", f"the arm stopped {short:.3f} m short of the release pose"
    tally.released_at = tcp_pose(task) @ np.linalg.inv(tally.tcp_in_object)
    task.agent.release()
    planner.carry_box(None)  # else the retreat's fallback plan still carries the released object's box
    tally.sim_time_s += planner.hold(config.settle_steps).sim_time_s
    retreat(planner, config, tally)
    return final, ""


def _back_up(planner: SuctionArm, config: PlaceConfig, tally: PlaceTally) -> None:
    """Lift the cup straight up by ``approach_m`` (still holding the object), where a straight plan goes there."""
    up = tcp_pose(planner.base_env)
    up[2, 3] += config.approach_m
    back = tally.plan(planner.plan_straight(pose_world=pose7(up)))
    if back.ok:
        tally.sim_time_s += planner.execute(back).sim_time_s


def retreat(planner: SuctionArm, config: PlaceConfig, tally: PlaceTally) -> None:
    """Back the cup off along its axis, ``retreat_m`` or, where no straight plan goes that far (a joint
    near its limit), half or a quarter of it; then lift it ``lift_m`` clear of everything within the
    target's ``spot_radius_m`` of it (the released object included): a cup that backed off a standing box
    at half its height would otherwise start its way home beside the box. Without any back-off the lift
    drags the cup up the object's side (a standing pitcher tipped over, joint 2 75 mrad from its limit). A
    missing straight plan skips that segment."""
    task = planner.base_env
    plan = tally.plan(planner.plan_straight_by(-config.retreat_m * tcp_pose(task)[:3, 2]))
    if plan.ok:
        tally.sim_time_s += planner.execute(plan).sim_time_s
    set_obstacles_around_released(planner, tally)
    up = tcp_pose(task)
    radius = config.spot_radius_m(task.model_ids[task.target_index], task._asset_set)
    up[2, 3] = max(up[2, 3], _highest_near(planner, up[:2, 3], radius)) + config.lift_m
    plan = tally.plan(planner.plan_straight(pose_world=pose7(up)))
    if not plan.ok:  # e.g. a joint limit on the straight line: any path there that avoids the scene
        plan = tally.plan(planner.plan_to_pose(pose_world=pose7(up), checked=True))
    if plan.ok:
        tally.sim_time_s += planner.execute(plan).sim_time_s


def _highest_near(planner: SuctionArm, xy: np.ndarray, radius_m: float) -> float:
    """Height of the highest obstacle point within ``radius_m`` of the world point ``xy`` (2,), metres (0
    when none)."""
    cloud = planner.obstacle_cloud_world()
    near = np.linalg.norm(cloud[:, :2] - xy, axis=1) <= radius_m
    return float(cloud[near, 2].max()) if near.any() else 0.0


def return_to_observe(planner: SuctionArm, tally: PlaceTally, may_disturb: bool = True) -> None:
    """Move the arm to its observe pose (out of the camera's view). With nothing in the cup, the path avoids
    everything on the table, the released target included (:func:`set_obstacles_around_released`): the arm
    ignoring it swept a cracker box placed upright 1.6 cm from its goal 0.24 m away. When no such path
    exists, or the cup still holds the target, the path ignores obstacles; unless ``may_disturb`` is False
    (the target placed at its goal), when the arm stays where it is: a bleach bottle placed with the cup
    beside it and the wrist at a joint limit was swept off the table by that path."""
    observe = planner.base_env.agent.keyframes["observe"].qpos
    plan = None
    if planner.base_env.agent.attached() is None:
        planner.carry_box(None)
        set_obstacles_around_released(planner, tally)
        plan = tally.plan(planner.plan_to_qpos(qpos=observe, avoid_obstacles=True, checked=True))
        if not plan.ok and not may_disturb:
            return
    if plan is None or not plan.ok:
        plan = tally.plan(planner.plan_to_qpos(qpos=observe, avoid_obstacles=False))
    if plan.ok:
        tally.sim_time_s += planner.execute(plan).sim_time_s


def set_obstacles_around_released(planner: SuctionArm, tally: PlaceTally) -> None:
    """Obstacles for moving away from a released target: a fresh frame's cloud (robot excluded, the target
    kept) and the surface of the target's bounding box where it was released (``tally.released_at``),
    sampled at the planner's voxel size. The arm beside the object hides most of it from the camera."""
    task = planner.base_env
    frame = CameraFrame.capture(task)
    cloud = obstacle_points(frame, task.robot_seg_ids)
    if tally.released_at is not None:
        lo, hi = bbox_min_max(task.model_ids[task.target_index], task._asset_set)
        box = box_surface_points(lo, hi, planner.config.obstacle_voxel_m)
        cloud = np.concatenate([cloud, (box @ tally.released_at[:3, :3].T + tally.released_at[:3, 3]).astype(cloud.dtype)])
    planner.set_obstacles(cloud)


def box_surface_points(lo: np.ndarray, hi: np.ndarray, step_m: float) -> np.ndarray:
    """(N, 3) points on the surface of the box [lo, hi] (each (3,), metres), on a grid of at most ``step_m``."""
    axes = [np.linspace(a, b, max(2, int(np.ceil((b - a) / step_m)) + 1)) for a, b in zip(lo, hi)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    on_face = np.any(np.isclose(grid, lo) | np.isclose(grid, hi), axis=1)
    return grid[on_face]


def plan_carrying(planner: SuctionArm, tcp_goal: np.ndarray, config: PlaceConfig, tally: PlaceTally) -> PlanResult:
    """RRTConnect to a TCP world pose around the obstacle cloud, with the held object's bounding box
    attached to the TCP in the collision checks (``carry_attached_box``), the path checked densely
    (``checked=True``): OMPL tests an edge only every ~0.15 rad, and a held object carried between those
    tests went through pile objects, the table and the arm's own links, and was knocked out of the cup.
    The obstacle voxels inside the box where it starts are left out of this plan
    (:func:`_voxels_in_held_box`)."""
    carry = config.carry_attached_box and planner.base_env.agent.attached() is not None
    if not carry:
        planner.carry_box(None)
        return planner.plan_to_pose(pose_world=pose7(tcp_goal), checked=True)
    planner.carry_box(*carried_box(planner.base_env, tally.tcp_in_object))
    with planner.obstacles_left_out(_voxels_in_held_box(planner)):
        return planner.plan_to_pose(pose_world=pose7(tcp_goal), checked=True)


def _voxels_in_held_box(planner: SuctionArm) -> np.ndarray:
    """(N,) bool over the obstacle voxels (:meth:`~aer.skills.motion.SuctionArm.obstacle_cloud_world`):
    those within one voxel of the carried box where it is now. The box bounds the held object, and a
    neighbour nested in its empty part (beside a drill's handle) put the start in collision: every plan
    then failed (34 of 34). Those points can only be left by moving away."""
    size, box_in_tcp = planner.carried_box
    box = tcp_pose(planner.base_env) @ box_in_tcp
    cloud = planner.obstacle_cloud_world()
    return np.all(np.abs((cloud - box[:3, 3]) @ box[:3, :3]) <= size / 2 + planner.config.obstacle_voxel_m, axis=1)


def carried_box(task, tcp_in_object: np.ndarray, shrink_m: float = 0.01) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """What the planner carries for the held target (:meth:`~aer.skills.motion.SuctionArm.carry_box`):
    (3,) size, metres, and (4, 4) pose in the TCP frame of the object's bounding box, shrunk by ``shrink_m``
    per side, and its convex hull in the TCP frame ((V, 3) vertices, metres; (F, 3) faces), full size, for
    the test against the arm. The box is shrunk so that the face under the cup does not count as touching
    the cup, nor the face let down at a release as touching the table (1 cm obstacle voxels at z = 0). Kept
    full size on the faces not held, the box changed the release plans: two sugar boxes placed upright at
    the goal were knocked over on the way back."""
    lo, hi = bbox_min_max(task.model_ids[task.target_index], task._asset_set)
    centre = np.eye(4)
    centre[:3, 3] = (lo + hi) / 2
    object_in_tcp = np.linalg.inv(tcp_in_object)
    vertices, faces = model_hull(task.model_ids[task.target_index], task._asset_set)
    hull = (vertices @ object_in_tcp[:3, :3].T + object_in_tcp[:3, 3], faces)
    return np.maximum(hi - lo - 2 * shrink_m, 0.005), object_in_tcp @ centre, hull


@functools.lru_cache(maxsize=16)
def model_hull(model_id: str, asset_set: str) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of the class's model in its canonical frame: (V, 3) float64 vertices, metres, and (F, 3)
    int32 faces (cached)."""
    hull = model_mesh(model_id, asset_set).convex_hull
    return np.asarray(hull.vertices, np.float64), np.asarray(hull.faces, np.int32)


def set_scene_obstacles(planner: SuctionArm) -> None:
    """Obstacles from a fresh top-camera frame, without the robot's links and the target."""
    task = planner.base_env
    frame = CameraFrame.capture(task)
    planner.set_obstacles(obstacle_points(frame, task.robot_seg_ids + [seg_id(task.target)]))


def ik_ok(planner: SuctionArm, tcp_pose_world: np.ndarray, tcp_in_object: np.ndarray, tally: PlaceTally) -> bool:
    """:func:`reaches_holding`, its wall time counted as planning."""
    start = time.perf_counter()
    try:
        return reaches_holding(planner, tcp_pose_world, tcp_in_object)
    finally:
        tally.planning_time_s += time.perf_counter() - start


def reaches_holding(planner: SuctionArm, tcp_pose_world: np.ndarray, tcp_in_object: np.ndarray) -> bool:
    """Whether IK reaches the (4, 4) TCP world pose holding the target by the grasp ``tcp_in_object`` (4, 4):
    an arm configuration with the arm and the target's bounding box (:func:`carried_box`) clear of the
    obstacle cloud, as :func:`plan_carrying` needs. The planner's carried box is put back after. Checked
    without the box, every cup turn of a regrasped drill passed, and its goal place then had no IK with
    the box."""
    saved_box, saved_hull = planner.carried_box, planner.carried_hull
    planner.carry_box(*carried_box(planner.base_env, tcp_in_object))
    try:
        return planner.reachable(pose_world=pose7(tcp_pose_world))
    finally:
        planner.carry_box(*(saved_box or (None,)), saved_hull)


def goal_reachable(planner: SuctionArm, tcp_in_object: np.ndarray, config: PlaceConfig) -> bool:
    """Whether IK, holding the target by the grasp ``tcp_in_object`` (4, 4), reaches some goal TCP pose
    (:func:`goal_tcp_candidates`, :func:`reaches_holding`)."""
    return any(reaches_holding(planner, tcp, tcp_in_object) for tcp in goal_tcp_candidates(planner.base_env, tcp_in_object, config))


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
