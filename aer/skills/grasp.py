"""Suction grasp of the target: candidates from its visible surface, then approach, touch, seal, lift.

Candidates are target pixels away from the mask's edges, each with the surface normal estimated from the
organised point cloud; the cup approaches along the normal. Two orderings:
- ``random``: uniform among valid candidates (ReorientBot-style);
- ``ranked``: flat patches with upward normals near the visible surface's centre first (our choice:
  a flat patch seals, an upward normal is easy to reach, the centre limits torque on the seal).
Success only if the target, not another object, is held after the lift. Never raises for a failure of
the world: every way of failing is a status in :class:`GraspOutcome`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import cv2
import numpy as np

from aer.config import check
from aer.vision.heightmap import CameraFrame, depth_to_world, obstacle_points
from aer_tasks.poses import nearest_quat, pose_matrix, quat_multiply, rotation_between, sim_pose_matrix, z_turn_quat

if TYPE_CHECKING:
    from aer.skills.motion import SuctionArm


_NORMAL_BASELINE_PX = 4


@dataclass(frozen=True)
class GraspConfig:
    """How grasps are chosen and executed."""

    ordering: Literal["ranked", "random"] = "ranked"
    """'ranked' (flat, upward, central first) or 'random' (ReorientBot-style, uniform among valid)."""
    edge_margin_px: int = 6
    """Candidates stay this many pixels inside the target's visible mask (about 1 cm at 1 m)."""
    pixel_stride: int = 3
    """Every n-th mask pixel (in u and v) is a candidate."""
    max_normal_angle_deg: float = 60.0
    """Candidates whose normal is further than this from straight up are dropped, degrees."""
    flatness_radius_px: int = 5
    """Neighbourhood whose normals must agree for a patch to count as flat, pixels."""
    max_plan_attempts: int = 8
    """Candidates tried for a plan to the pre-grasp pose before giving up. Only candidates with IK for some cup
    turn count: those without are skipped (a pitcher 0.86-0.96 m from the robot's base, beyond reach at its
    centre, had IK on its near side only, on candidates ranked 18th to 34th)."""
    seal_attempts: int = 6
    """Candidates the cup goes to at most: after a touch without a seal, or no touch, it backs off to that
    candidate's pre-grasp pose and tries the next planned one. A lying cracker box's central candidate
    sits on the seam of its collision pieces (the model's mid-plane), where the contact normals fall
    outside the seal angle: with one attempt that grasp failed although its neighbours seal. With 3, fully
    visible targets were left: a mustard bottle's first three candidates lay 43-46 deg up its curved side,
    its 4th sealed; a sugar box's 5th sealed."""
    min_spacing_m: float = 0.015
    """Candidates tried one after another are at least this far apart, metres."""
    approach_distance_m: float = 0.06
    """Pre-grasp pose: this far out along the normal, metres."""
    overshoot_m: float = 0.02
    """The approach aims this far past the surface and stops on contact, metres."""
    lift_m: float = 0.10
    """Lift after sealing, metres; where no straight lift that high has a plan (the pose out of reach at
    the cup's orientation, or a joint limit on the way), half of it, then a quarter: a drill sealed
    beside the robot's base with the wrist near its limits could lift 6 cm and not 10, and left on the table it had no way out for the planner with its box attached."""
    approach_speed_m_s: float = 0.1
    """Largest TCP speed of the straight approach into contact, m/s: the cup meets the object at most this fast
    (at 0.2 m/s a lying cracker box rocked on the impact and the cup touched an edge outside the seal angle)."""

    def __post_init__(self):
        check(self.edge_margin_px >= 0 and self.pixel_stride >= 1, "edge_margin_px", "margin >= 0 and stride >= 1 needed")
        check(0 < self.max_normal_angle_deg <= 90, "max_normal_angle_deg", "must be in (0, 90]")
        check(self.flatness_radius_px >= 1, "flatness_radius_px", "must be >= 1")
        check(self.max_plan_attempts >= 1, "max_plan_attempts", "must be >= 1")
        check(self.seal_attempts >= 1, "seal_attempts", "must be >= 1")
        check(self.approach_distance_m > 0 and self.overshoot_m >= 0 and self.lift_m > 0, "approach_distance_m", "distances must be positive")
        check(self.approach_speed_m_s > 0, "approach_speed_m_s", f"must be > 0 m/s, got {self.approach_speed_m_s}")


@dataclass(frozen=True)
class GraspCandidate:
    """One place to put the cup."""

    position: np.ndarray
    """(3,) world point on the target's surface, metres."""
    normal: np.ndarray
    """(3,) unit outward surface normal (towards the camera), world."""
    score: float
    """Higher is tried first with ``ordering='ranked'``."""


@dataclass(frozen=True)
class GraspOutcome:
    """What one grasp attempt did."""

    status: str
    """'ok'; or 'no_candidate' (nothing graspable visible), 'no_plan' (no candidate reachable),
    'no_contact' (the cup touched nothing), 'no_seal' (touched but suction did not attach),
    'wrong_object' (another object was attached), 'dropped' (lost during the lift)."""
    reason: str
    attached_index: int | None
    """Index (in the task's objects) of what the cup holds after the lift, or None."""
    candidate: GraspCandidate | None
    """The candidate executed (None if none was)."""
    candidates_tried: int
    """Candidates planned for: those with IK for some cup turn (see ``GraspConfig.max_plan_attempts``)."""
    sim_time_s: float
    """Simulated robot execution time, seconds."""
    planning_time_s: float
    """Wall time spent planning, seconds."""
    tcp_in_object: np.ndarray | None = None
    """(4, 4) TCP pose in the target's model frame when the cup sealed, from the ``object_pose`` estimate
    given to :func:`grasp` (None without one): what the place needs to know about the grasp."""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def grasp_candidates(frame: CameraFrame, target_id: int, config: GraspConfig, rng: np.random.Generator) -> list[GraspCandidate]:
    """Valid candidates on the target's visible surface, in the order ``config.ordering`` tries them."""
    mask = (frame.segmentation == target_id) & (frame.depth_m > 0)
    if config.edge_margin_px:
        kernel = np.ones((2 * config.edge_margin_px + 1,) * 2, np.uint8)
        mask = cv2.erode(mask.astype(np.uint8), kernel) > 0
    points = depth_to_world(frame.depth_m, frame.intrinsic, frame.world_to_cam)
    normals = _normals(points, frame)
    flat = _flatness(normals, config.flatness_radius_px)
    grid = np.zeros_like(mask)
    grid[:: config.pixel_stride, :: config.pixel_stride] = True
    v, u = np.nonzero(mask & grid)
    up = normals[v, u, 2]
    keep = up >= np.cos(np.radians(config.max_normal_angle_deg))
    v, u = v[keep], u[keep]
    if v.size == 0:
        return []
    position, normal = points[v, u].astype(np.float64), normals[v, u].astype(np.float64)
    centre = position.mean(0)
    spread = np.linalg.norm(position - centre, axis=1) / (np.linalg.norm(position - centre, axis=1).max() + 1e-9)
    score = flat[v, u] + normal[:, 2] - 0.5 * spread
    order = np.argsort(-score) if config.ordering == "ranked" else rng.permutation(v.size)
    return [GraspCandidate(position[i], normal[i], float(score[i])) for i in order]


def grasp(
    planner: SuctionArm, *, frame: CameraFrame, target_id: int, target_index: int, config: GraspConfig,
    rng: np.random.Generator, object_pose: np.ndarray | None = None, prefer_grasp: Callable[[np.ndarray], bool] | None = None,
) -> GraspOutcome:
    """Try to pick the target (segmentation id ``target_id``, object index ``target_index``) seen in ``frame``.

    ``object_pose``: (4, 4) estimated model -> world pose of the target (``aer.vision.pose_estimation``); when
    given, the outcome carries the grasp in the object's frame.

    ``prefer_grasp`` (with ``object_pose``): whether what follows (the place) can use a grasp, given as the
    (4, 4) TCP pose in the object's frame at the seal (the candidate's surface point, one cup turn): for each
    candidate, the turns it accepts are tried first; its wall time counts as planning.

    On success the arm holds the target ``lift_m`` above where it was (or the highest fallback lift that had
    a plan); otherwise whatever was attached is released and the arm is left where the attempt ended (the
    caller sends it back to observe).
    """
    task = planner.base_env
    candidates = grasp_candidates(frame, target_id, config, rng)
    if not candidates:
        return GraspOutcome("no_candidate", "no graspable target pixel in view", None, None, 0, 0.0, 0.0)
    planner.set_obstacles(obstacle_points(frame, task.robot_seg_ids))
    spread = _spread(candidates, config.min_spacing_m)
    planning, sim, tried, executed, reason, missed = 0.0, 0.0, 0, 0, f"none of {len(spread)} candidates passed IK", None
    for candidate in spread:
        if tried == config.max_plan_attempts:
            break
        pre_position = candidate.position + candidate.normal * config.approach_distance_m
        start = time.perf_counter()
        turns = _cup_turns(candidate, None if object_pose is None else prefer_grasp, object_pose)
        planning += time.perf_counter() - start
        counted = False  # the candidate counts once a turn of it has IK
        for quat in turns:
            pose = np.concatenate([pre_position, quat])
            start = time.perf_counter()
            reachable = planner.reachable(pose_world=pose)
            planning += time.perf_counter() - start
            if not reachable:
                continue
            if not counted:
                tried, counted = tried + 1, True
            pre = planner.plan_to_pose(pose_world=pose)
            planning += pre.planning_time_s
            if not pre.ok:
                reason = pre.reason
                continue
            approach = _approach(planner, candidate, quat, pre.trajectory[-1], config)
            planning += approach.planning_time_s
            if not approach.ok:  # no straight line into contact from there (a joint limit on the way): the next turn
                reason = f"approach: {approach.reason}"
                continue
            outcome = _execute(planner, task, candidate, quat, pre, approach, target_index, config, tried, planning)
            outcome = dataclasses.replace(outcome, sim_time_s=outcome.sim_time_s + sim)
            executed += 1
            if outcome.status not in ("no_seal", "no_contact") or executed == config.seal_attempts:
                return _in_object_frame(outcome, object_pose)
            back_sim, back_planning = _back_off(planner, pose)
            missed, sim, planning = outcome, outcome.sim_time_s + back_sim, outcome.planning_time_s + back_planning
            break  # the next candidate
    if missed is not None:  # the last executed candidate's failure, with every attempt's time
        return dataclasses.replace(missed, candidates_tried=tried, sim_time_s=sim, planning_time_s=planning)
    return GraspOutcome("no_plan", reason, None, None, tried, sim, planning)


def _back_off(planner: SuctionArm, pre_pose: np.ndarray) -> tuple[float, float]:
    """Back the cup straight off to the pre-grasp pose ``pre_pose`` [x, y, z, qw, qx, qy, qz] after a missed
    seal; returns (robot time, planning wall time), seconds (no move when no straight plan exists: the next
    approach starts where the cup is)."""
    back = planner.plan_straight(pose_world=pre_pose)
    return (planner.execute(back).sim_time_s if back.ok else 0.0), back.planning_time_s


def _spread(candidates: list[GraspCandidate], spacing_m: float) -> list[GraspCandidate]:
    """Keep the order but drop candidates within ``spacing_m`` of one kept earlier (so failed tries differ)."""
    kept: list[GraspCandidate] = []
    for candidate in candidates:
        if all(np.linalg.norm(candidate.position - k.position) >= spacing_m for k in kept):
            kept.append(candidate)
    return kept


def _cup_turns(candidate: GraspCandidate, prefer_grasp: Callable[[np.ndarray], bool] | None, object_pose: np.ndarray | None) -> list[np.ndarray]:
    """(4,) wxyz TCP orientations against the candidate's normal, turned about the (round) cup's axis by 0, 90,
    -90, 180 deg (the arm may reach one turn and not another); those whose grasp in the frame of
    ``object_pose`` (4, 4) ``prefer_grasp`` accepts first."""
    base = _cup_against(candidate.normal)
    turns = [quat_multiply(base, z_turn_quat(a)) for a in (0.0, np.pi / 2, -np.pi / 2, np.pi)]
    if prefer_grasp is None:
        return turns
    to_object = np.linalg.inv(object_pose)
    return sorted(turns, key=lambda quat: not prefer_grasp(to_object @ pose_matrix(candidate.position, quat)))


def _approach(planner: SuctionArm, candidate: GraspCandidate, quat: np.ndarray, start_qpos: np.ndarray | None, config: GraspConfig):
    """The straight approach to ``overshoot_m`` past the candidate's surface, cup orientation ``quat`` (4,) wxyz,
    at most ``approach_speed_m_s``, from the joints ``start_qpos`` (7,) (None: the arm's current ones). Planned
    from the pre-grasp plan's end before the arm moves, so a pre-grasp pose with no straight way in (a box
    beside the base, the wrist at a joint limit on the way down) costs no motion and the next cup turn or
    candidate is tried."""
    touch_goal = candidate.position - candidate.normal * config.overshoot_m
    return planner.plan_straight(pose_world=np.concatenate([touch_goal, quat]), start_qpos=start_qpos, max_tcp_speed_m_s=config.approach_speed_m_s)


def _execute(planner, task, candidate: GraspCandidate, quat, pre, approach, target_index: int, config: GraspConfig, tried: int, planning: float) -> GraspOutcome:
    """Go to the pre-grasp pose (plan ``pre``), in along the approach until the cup touches, seal and lift. The
    approach is planned again from where the arm stopped (it tracks ``pre`` within a few mrad), as the cup
    would move from there; ``approach``, planned from ``pre``'s end, is the fallback."""
    sim = planner.execute(pre).sim_time_s
    replanned = _approach(planner, candidate, quat, None, config)
    planning += replanned.planning_time_s
    approach = replanned if replanned.ok else approach
    agent = task.agent
    touching = lambda: any(agent.is_contacting(o) for o in task.objects)  # noqa: E731
    sim += planner.execute(approach, stop_when=touching).sim_time_s
    if not touching():
        return GraspOutcome("no_contact", "the cup reached the end of the approach without touching", None, candidate, tried, sim, planning)
    held = agent.activate(task.objects)
    if held is None:
        return GraspOutcome("no_seal", "touching, but no contact normal within the seal angle", None, candidate, tried, sim, planning)
    sealed_at = sim_pose_matrix(task.agent.tcp.pose)
    lift = planner.plan_straight_by(np.array([0.0, 0.0, config.lift_m]))
    planning += lift.planning_time_s
    if lift.ok:
        sim += planner.execute(lift).sim_time_s
    held_index = _index_of(task, agent.attached())
    if held_index == target_index:
        return GraspOutcome("ok", "", held_index, candidate, tried, sim, planning, tcp_in_object=sealed_at)
    agent.release()
    if held_index is None:
        return GraspOutcome("dropped", f"the object slipped off during the lift: {drop_detail(task)}", None, candidate, tried, sim, planning)
    return GraspOutcome("wrong_object", f"attached object {held_index}, not the target", held_index, candidate, tried, sim, planning)


def _in_object_frame(outcome: GraspOutcome, object_pose: np.ndarray | None) -> GraspOutcome:
    """Turn the TCP's world pose at sealing (kept in ``tcp_in_object`` by ``_execute``) into the object frame."""
    if outcome.tcp_in_object is None or object_pose is None:
        return dataclasses.replace(outcome, tcp_in_object=None)
    return dataclasses.replace(outcome, tcp_in_object=np.linalg.inv(object_pose) @ outcome.tcp_in_object)


def drop_detail(task) -> str:
    """How the held object last fell from the cup (the slip check's :class:`aer_tasks.agent.Drop`), with
    the pile's objects named by class: 'slipped 1.2 cm in the cup while touching 035_power_drill (obj_03),
    table'."""
    drop = task.agent.last_drop
    if drop is None:
        return "the slip check recorded no drop"
    names = object_labels(task)
    return dataclasses.replace(drop, touching=tuple(names.get(n, n) for n in drop.touching)).text()


def object_labels(task) -> dict[str, str]:
    """{actor name: how a record names it} for the pile's objects, e.g. {'obj_03': '035_power_drill (obj_03)'}."""
    return {obj.name: f"{model_id} ({obj.name})" for obj, model_id in zip(getattr(task, "objects", ()), getattr(task, "model_ids", ()))}


def _index_of(task, actor) -> int | None:
    if actor is None:
        return None
    for i, obj in enumerate(task.objects):
        if obj is actor:
            return i
    return None


def _cup_against(normal: np.ndarray) -> np.ndarray:
    """(4,) wxyz TCP orientation whose +z (out of the cup) points into the surface (-normal), with the
    smallest turn from the straight-down cup."""
    tilt = rotation_between(np.array([0.0, 0.0, -1.0]), -normal / np.linalg.norm(normal))
    cup_down = np.diag([1.0, -1.0, -1.0])  # 180 deg about x: the straight-down cup
    return nearest_quat(tilt @ cup_down)


def _normals(points: np.ndarray, frame: CameraFrame) -> np.ndarray:
    """(H, W, 3) unit normals of the organised cloud (central differences over +-4 pixels: the depth is
    whole millimetres, so a short baseline tilts normals by up to ~15 deg), oriented towards the camera."""
    k = _NORMAL_BASELINE_PX
    du = np.zeros_like(points)
    dv = np.zeros_like(points)
    du[:, k:-k] = points[:, 2 * k :] - points[:, : -2 * k]
    dv[k:-k] = points[2 * k :] - points[: -2 * k]
    normal = np.cross(du, dv)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True) + 1e-12
    camera = -frame.world_to_cam[:3, :3].T @ frame.world_to_cam[:3, 3]
    facing = np.sum(normal * (camera - points), axis=-1) < 0
    normal[facing] *= -1
    return normal


def _flatness(normals: np.ndarray, radius_px: int) -> np.ndarray:
    """(H, W) in [0, 1]: length of the mean normal over a (2r+1)^2 window (1 = all normals agree)."""
    size = (2 * radius_px + 1, 2 * radius_px + 1)
    mean = np.stack([cv2.blur(normals[..., i], size) for i in range(3)], -1)
    return np.linalg.norm(mean, axis=-1)
