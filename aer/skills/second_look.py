"""A second look at a held target whose pose estimate left a doubt, so the place starts from the right pose.

The grasp-time estimate (:func:`aer.vision.pose_estimation.target_pose`) is in doubt when it has rivals
(fits about as good, turned more than 30 deg from it: a spouted mustard bottle's front and back, a pitcher end
over end) or when colour could not tell a box's twins apart. Both are one top view's limits, so:

1. a box whose only doubt is colour is first looked at again where it hangs after the lift (no motion:
   the pile no longer hides its sides), and the twin of the estimate that view's colours pick is kept;
   when no twin agrees with that view's own estimate (the first fit was off in geometry too), the two are
   contested on it, as the check below does;
2. otherwise, or if that did not settle it, the cup turns the object under the top camera so that the
   hypotheses would look most different (the turn of ``turns_deg`` about a horizontal world axis whose
   predicted views differ most, :func:`view_difference`), a frame is taken there and the hypothesis that
   fits it best is kept (:func:`aer.vision.pose_estimation.choose_among`), the view's own fit among them
   (every hypothesis of a cluttered top view can be wrong); a tie is turned again to tell the tied apart,
   up to ``max_views`` views.

An estimate not in doubt is checked on the view after the lift (:func:`check_after_lift`): the top view
of a pile can fit a box 90 deg off as well as the truth and raise no doubt. An estimate made afresh from
that view (no pile around the target) that agrees replaces it, being the closer; one that disagrees is
contested with it on that view, and a tie is a doubt that the turned look settles.
:func:`settle_estimate` is the one entry: the look again for an estimate in doubt, the check otherwise.

Every hypothesis moves with the cup: the object's pose under hypothesis ``h`` (model -> world at the
seal) is ``tcp_now @ inv(tcp_at_seal) @ h``. The result is the grasp in the chosen hypothesis's frame
(``GraspOutcome.tcp_in_object``) and a verdict for the record. Frames: world metres, table top z = 0;
poses are (4, 4) float64 homogeneous matrices.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from aer.skills.place_config import SecondLookConfig
from aer.skills.place_motions import carried_box, set_scene_obstacles
from aer.vision.appearance import SAME_LOOK
from aer.vision.heightmap import CameraFrame
from aer.vision.pose_error import pose_error
from aer.vision.pose_estimation import (
    PoseEstimate,
    PoseEstimationConfig,
    camera_centre,
    choose_among,
    estimate_pose,
    geometric_twins,
    model_chromaticity,
    model_normals,
    model_points,
    seen_points,
    twin_closest_to,
)
from aer_tasks import layout
from aer_tasks.objects import bbox_min_max
from aer_tasks.poses import pose7, pose_from_rotation, sim_pose_matrix

if TYPE_CHECKING:
    from aer.skills.grasp import GraspOutcome
    from aer.skills.motion import SuctionArm

__all__ = ["check_after_lift", "estimate_in_cup", "look_again", "settle_estimate", "view_difference"]


DIFFERENCE_PERCENTILE = 98.0
"""Percentile of the point-wise differences between two predicted views that :func:`view_difference`
reports: what sticks out (a cap, a spout), not the smooth body that a refit of the other hypothesis absorbs."""
COLOUR_DIFFERENCE_M = 0.02
"""A predicted point whose nearest point of the other view has another colour differs by this, metres."""


def settle_estimate(
    planner: SuctionArm, outcome: GraspOutcome, estimate: PoseEstimate, *, target_id: int, asset_set: str,
    pose_config: PoseEstimationConfig, config: SecondLookConfig,
) -> tuple[GraspOutcome, str]:
    """After a grasp made with the pose estimate ``estimate``: :func:`look_again` when it is in doubt, else
    :func:`check_after_lift` (same arguments and returns)."""
    settle = look_again if estimate.in_doubt else check_after_lift
    return settle(planner, outcome, estimate, target_id=target_id, asset_set=asset_set, pose_config=pose_config, config=config)


def check_after_lift(
    planner: SuctionArm, outcome: GraspOutcome, estimate: PoseEstimate, *, target_id: int, asset_set: str,
    pose_config: PoseEstimationConfig, config: SecondLookConfig,
) -> tuple[GraspOutcome, str]:
    """Check ``estimate`` (the grasp-time ICP estimate, not in doubt) on a frame of the target where it hangs
    after the lift, away from the pile: an estimate made afresh from it is weighed against the grasp's frame
    (:func:`_weigh_lifted_fit`); none leaves the outcome as it is. Where probed, an agreeing fresh fit was
    0.04-0.12 deg from the truth where the grasp-time estimates were 1.1-10.1 deg off. Returns the outcome and the verdict (``estimate.appearance`` unless corrected or turned)."""
    task = planner.base_env
    if not config.check_after_lift or estimate.method != "icp":
        return outcome, estimate.appearance
    fresh, view = _lifted_fit(task, target_id, asset_set, pose_config)
    if not fresh.ok:
        return outcome, estimate.appearance
    return _weigh_lifted_fit(planner, outcome, estimate, fresh, view, estimate.appearance, target_id, asset_set, pose_config, config)


def _weigh_lifted_fit(planner, outcome: GraspOutcome, estimate: PoseEstimate, fresh: PoseEstimate, view: tuple, kept: str, target_id: int,
                      asset_set: str, pose_config: PoseEstimationConfig, config: SecondLookConfig) -> tuple[GraspOutcome, str]:
    """The held target's pose as ``outcome``'s grasp frame has it (``estimate`` made at the seal) against
    ``fresh``, a fit of the held ``view`` (:func:`_lifted_fit`), and against the grasp's frame turned half
    round each of its axes (:func:`_half_turns`: the turns a partial top view confuses). All are refined on
    that view and contested (:func:`choose_among`):

    - rivals (fits as good, turned away from the winner) are a doubt the turned look settles (a pitcher's
      grasp-time estimate half-turned about its axis fitted the lifted view no better than its half turn,
      the truth; the view's own fit was far off);
    - a winner that agrees with the grasp's frame gives the grasp in its frame (:func:`_refit`) and the
      verdict ``kept``: refined from the grasp's frame too, the view's fit escapes its own local minima (a
      cracker box's fresh fit 9 mm / 4 deg off, the grasp's frame refined to 0.1 mm / 0.05 deg);
    - a winner turned more than ``min_correction_deg`` from it, on a view of at least ``refit_min_points``
      points, gives the grasp in its frame ('corrected_after_lift');
    - anything else is a doubt between the two (a winner nearer than that, or one on too few points: a
      sugar box held by its big face showed under a hundred, whose colours picked a fit 88 deg off over a
      right grasp-time estimate). Returns the outcome and the verdict (the turned look's, :func:`look_again`, on a doubt)."""
    task = planner.base_env
    model_id, tcp = task.model_ids[task.target_index], _tcp(task)
    moved = tcp @ np.linalg.inv(outcome.tcp_in_object)  # the grasp's frame, moved with the cup
    points, colours, camera = view
    contest = choose_among(points, [moved, fresh.matrix, *_half_turns(moved, model_id, asset_set)], model_id, asset_set, pose_config, camera, colours)
    if not contest.ok:
        return outcome, kept
    agrees = _agree(contest.matrix, moved, model_id, asset_set, config)
    if agrees and not contest.rivals:
        return _refit(outcome, contest, tcp, config), kept
    if not contest.in_doubt and len(points) >= config.refit_min_points and pose_error(contest.matrix, moved, model_id, asset_set)[1] > config.min_correction_deg:
        return _with_grasp(outcome, contest.matrix, tcp), "corrected_after_lift"
    others = [h for h in (contest.matrix, *contest.rivals) if not _agree(h, moved, model_id, asset_set, config)]
    at_seal = _sealed(estimate, outcome) @ np.linalg.inv(tcp)
    doubt = dataclasses.replace(estimate, rivals=tuple(at_seal @ h for h in others))  # the grasp's frame and the others, at the seal
    return _turn_and_look(planner, outcome, doubt, target_id, asset_set, pose_config, config) if config.enabled else (outcome, "ambiguous")


def _half_turns(pose: np.ndarray, model_id: str, asset_set: str) -> list[np.ndarray]:
    """(4, 4) ``pose`` turned 180 deg about each of its model x, y and z axes through the bounding box's
    centre: end over end, and about a pitcher's or bottle's own axis."""
    lo, hi = bbox_min_max(model_id, asset_set)
    centre = (lo + hi) / 2
    turns = []
    for axis in np.eye(3):
        turn = pose_from_rotation(np.zeros(3), Rotation.from_rotvec(np.pi * axis).as_matrix())
        turn[:3, 3] = centre - turn[:3, :3] @ centre
        turns.append(pose @ turn)
    return turns


def _agree(pose: np.ndarray, other: np.ndarray, model_id: str, asset_set: str, config: SecondLookConfig) -> bool:
    """Whether two (4, 4) poses are the same within the check's tolerances (up to the class's symmetries)."""
    distance, angle = pose_error(pose, other, model_id, asset_set)
    return distance <= config.disagreement_m and angle <= config.disagreement_deg


def look_again(
    planner: SuctionArm, outcome: GraspOutcome, estimate: PoseEstimate, *, target_id: int, asset_set: str,
    pose_config: PoseEstimationConfig, config: SecondLookConfig,
) -> tuple[GraspOutcome, str]:
    """Settle the doubt of ``estimate`` (the grasp-time estimate, ``in_doubt``) about the target ``outcome``
    holds. Returns the outcome (its ``tcp_in_object`` from the chosen hypothesis, its robot and planning
    time grown by the motion) and the verdict: 'resolved_after_lift' (the view in place decided),
    'corrected_after_lift' (that view's own estimate beat every twin of the first), 'resolved_by_turn'
    (the turned view did), 'ambiguous' (neither: the grasp-time estimate stands) or 'dropped_while_turning'."""
    task = planner.base_env
    if not estimate.rivals:
        held, view = _lifted_fit(task, target_id, asset_set, pose_config)
        if held.ok and held.appearance == "resolved":
            sealed, model_id = _sealed(estimate, outcome), task.model_ids[task.target_index]
            twin = twin_closest_to(estimate.matrix, sealed @ np.linalg.inv(_tcp(task)) @ held.matrix, model_id, asset_set)
            estimate, outcome = dataclasses.replace(estimate, matrix=twin), _with_grasp(outcome, twin, sealed)
            if not config.check_after_lift:
                return outcome, "resolved_after_lift"
            # weighed against the held view's fit: a twin it agrees with is refined, one it does not is contested
            # (every twin of a fit 90 deg off is 90 deg off: off in geometry, not only in colour)
            return _weigh_lifted_fit(planner, outcome, estimate, held, view, "resolved_after_lift", target_id, asset_set, pose_config, config)
    if not config.enabled:
        return outcome, "ambiguous"
    return _turn_and_look(planner, outcome, estimate, target_id, asset_set, pose_config, config)


def _turn_and_look(planner, outcome, estimate: PoseEstimate, target_id, asset_set, pose_config, config: SecondLookConfig):
    """Up to ``config.max_views`` turned views of the held target, each contesting the hypotheses still in
    the running (:func:`_contest_in_view`): the first clear winner gives the grasp in its frame
    ('resolved_by_turn'); a tie keeps only the tied for the next view, turned again to tell them apart. When
    no view decides, the last view's best fit stands ('ambiguous'), or the grasp-time estimate when no view
    was seen."""
    task = planner.base_env
    model_id = task.model_ids[task.target_index]
    now = _tcp(task) @ np.linalg.inv(_sealed(estimate, outcome))
    candidates, seen = [now @ h for h in (estimate.matrix, *estimate.rivals)], None
    set_scene_obstacles(planner)
    planner.carry_box(*carried_box(task, outcome.tcp_in_object))
    for _ in range(config.max_views):
        outcome, motion = _turn_to_view(planner, outcome, candidates, model_id, asset_set, config)
        if motion is None:
            break
        if task.agent.attached() is None:
            return outcome, "dropped_while_turning"
        candidates = [motion @ c for c in candidates]
        contest = _contest_in_view(task, candidates, target_id, asset_set, pose_config, own_fit=seen is None)
        if contest is None:  # the arm hid the target: the next turn shows another side
            continue
        seen = contest
        outcome = _with_grasp(outcome, seen.matrix, _tcp(task))
        if not seen.in_doubt:
            return outcome, "resolved_by_turn"
        candidates = [seen.matrix, *seen.rivals]
    return outcome, "ambiguous"


def _turn_to_view(planner, outcome: GraspOutcome, candidates: list[np.ndarray], model_id: str, asset_set: str,
                  config: SecondLookConfig) -> tuple[GraspOutcome, np.ndarray | None]:
    """Turn the held target to the view that tells ``candidates`` (each (4, 4) model -> world now) apart best
    (:func:`view_difference` over :func:`_turns`), the first of them that plans. A single candidate is in
    doubt by colour only: it is told from its geometric twins. Returns the outcome with the robot and
    planning time grown, and the world motion made ((4, 4) from the object's pose before to after), None when
    no view differs by ``config.min_difference_m`` or none plans."""
    task = planner.base_env
    shown = candidates + ([] if len(candidates) > 1 else geometric_twins(candidates[0], model_id, asset_set)[1:])
    camera = np.asarray(layout.CAMERA_EYE)  # the top camera's centre (fixed)
    motions = _turns(candidates, model_id, asset_set, config)
    ranked = sorted(
        ((view_difference([m @ h for h in shown], model_id, asset_set, camera), -_turn_of(m), i) for i, m in enumerate(motions)), reverse=True
    )
    tcp, planning = _tcp(task), 0.0
    for difference, _, index in ranked:
        if difference < config.min_difference_m:
            break
        plan = planner.plan_to_pose(pose_world=pose7(motions[index] @ tcp))
        planning += plan.planning_time_s
        if plan.ok:
            sim = planner.execute(plan).sim_time_s
            grown = dataclasses.replace(outcome, sim_time_s=outcome.sim_time_s + sim, planning_time_s=outcome.planning_time_s + planning)
            return grown, _tcp(task) @ np.linalg.inv(tcp)
    return dataclasses.replace(outcome, planning_time_s=outcome.planning_time_s + planning), None


def _contest_in_view(task, candidates: list[np.ndarray], target_id: int, asset_set: str, pose_config: PoseEstimationConfig, *,
                     own_fit: bool) -> PoseEstimate | None:
    """The fit a new top frame of the held target supports among ``candidates`` (each (4, 4) model -> world
    now), with ``own_fit`` also the view's own fit and its rivals, all refined on it (:func:`choose_among`);
    None when the view shows too little of the target or nothing fits. The first view seen brings its own
    fit because every hypothesis of a cluttered top view can be wrong: a pitcher's four were 87-179 deg off
    where the turned view's own fit was 0.05 deg off. Later views only decide
    among the tied, whom the earlier ones left in the running."""
    if own_fit:
        own, (points, colours, camera) = _lifted_fit(task, target_id, asset_set, pose_config)
        joining = (own.matrix, *own.rivals) if own.ok else ()
    else:
        (points, colours, camera), joining = _held_view(CameraFrame.capture(task), target_id), ()
    model_id = task.model_ids[task.target_index]
    seen = choose_among(points, [*candidates, *joining], model_id, asset_set, pose_config, camera, colours)
    return seen if seen.ok else None


def view_difference(hypotheses: list[np.ndarray], model_id: str, asset_set: str, camera: np.ndarray) -> float:
    """How well a view tells ``hypotheses`` (each a (4, 4) model -> world pose of the object in that view)
    apart, metres: over every pair, the smallest ``DIFFERENCE_PERCENTILE``-th percentile of the distance
    from each camera-facing model point one predicts to the nearest the other predicts (both ways; a
    nearest point of another colour counts ``COLOUR_DIFFERENCE_M``). ``camera``: (3,) world position,
    metres. Self-occlusion and the cup are ignored."""
    points, normals, chroma = model_points(model_id, asset_set), model_normals(model_id, asset_set), model_chromaticity(model_id, asset_set)
    views = []
    for pose in hypotheses:
        posed = points @ pose[:3, :3].T + pose[:3, 3]
        facing = np.sum((normals @ pose[:3, :3].T) * (camera - posed), axis=1) > 0
        views.append((posed[facing], None if chroma is None else chroma[facing]))
    pairs = [np.concatenate([_differences(views[i], views[j]), _differences(views[j], views[i])])
             for i in range(len(views)) for j in range(i + 1, len(views))]
    return float(min(np.percentile(d, DIFFERENCE_PERCENTILE) if len(d) else 0.0 for d in pairs)) if pairs else 0.0


def _differences(seen: tuple, other: tuple) -> np.ndarray:
    """(N,) distance, metres, from each of ``seen``'s points (points (N, 3), chroma (N, 3) or None) to the
    nearest of ``other``'s, at least ``COLOUR_DIFFERENCE_M`` where that point has another colour."""
    if len(seen[0]) == 0 or len(other[0]) == 0:
        return np.zeros(0)
    distance, index = cKDTree(other[0]).query(seen[0])
    if seen[1] is not None:
        recoloured = np.sum((seen[1] - other[1][index]) ** 2, axis=1) > SAME_LOOK
        distance = np.where(recoloured, np.maximum(distance, COLOUR_DIFFERENCE_M), distance)
    return distance


def _turns(hypotheses: list[np.ndarray], model_id: str, asset_set: str, config: SecondLookConfig) -> list[np.ndarray]:
    """(4, 4) world motions that move the object's bounding-box centre (under the first of ``hypotheses``)
    to ``look_xyz`` and turn it by each of ``turns_deg`` about the world x and y axes and about the axis that
    turns the first hypothesis into each other one (a turn about it shows the side where they differ)."""
    lo, hi = bbox_min_max(model_id, asset_set)
    first = hypotheses[0]
    centre = first[:3, :3] @ ((lo + hi) / 2) + first[:3, 3]
    to_origin = pose_from_rotation(-centre, np.eye(3))
    axes = [np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])]
    for other in hypotheses[1:]:
        rotvec = Rotation.from_matrix(other[:3, :3] @ first[:3, :3].T).as_rotvec()
        if np.linalg.norm(rotvec) > 1e-6:
            axes.append(rotvec / np.linalg.norm(rotvec))
    return [pose_from_rotation(np.asarray(config.look_xyz), Rotation.from_rotvec(np.deg2rad(turn) * axis).as_matrix()) @ to_origin
            for axis in axes for turn in config.turns_deg]


def _turn_of(motion: np.ndarray) -> float:
    """The rotation angle of a (4, 4) motion, degrees."""
    return float(np.degrees(np.arccos(np.clip((np.trace(motion[:3, :3]) - 1) / 2, -1.0, 1.0))))


def _sealed(estimate: PoseEstimate, outcome: GraspOutcome) -> np.ndarray:
    """(4, 4) the TCP's world pose at the seal (the grasp is known in the estimate's frame)."""
    return estimate.matrix @ outcome.tcp_in_object


def _refit(outcome: GraspOutcome, fit: PoseEstimate, tcp: np.ndarray, config: SecondLookConfig) -> GraspOutcome:
    """``outcome`` with the grasp in the frame of ``fit``, a lifted view's fit that agrees with it (free of
    the pile, the closer), seen with the TCP at ``tcp`` (4, 4); unchanged when ``fit`` rests on fewer than
    ``config.refit_min_points`` points (the cup hides most of the target)."""
    return _with_grasp(outcome, fit.matrix, tcp) if fit.num_points >= config.refit_min_points else outcome


def _with_grasp(outcome: GraspOutcome, object_pose: np.ndarray, tcp: np.ndarray) -> GraspOutcome:
    """``outcome`` with the grasp in the frame of ``object_pose`` (4, 4), seen with the TCP at ``tcp`` (4, 4)."""
    return dataclasses.replace(outcome, tcp_in_object=np.linalg.inv(object_pose) @ tcp)


def estimate_in_cup(
    planner: SuctionArm, outcome: GraspOutcome, *, target_id: int, asset_set: str, pose_config: PoseEstimationConfig,
    config: SecondLookConfig,
) -> tuple[GraspOutcome, str]:
    """For a grasp made without a pose estimate (the one before it failed): estimate the target in the cup,
    from a new top view (the pile no longer around it), and give the outcome the grasp in that estimate's
    frame; an estimate in doubt is settled by the turned look, as a grasp-time one would be (taken as it was,
    a pitcher's in-cup fit 27.9 deg off with a rival was placed 28 deg off). Returns
    the outcome and the verdict (the estimate's appearance or :func:`look_again`'s), or the outcome unchanged
    and 'failed_in_cup' when this estimate fails too."""
    task = planner.base_env
    held, _ = _lifted_fit(task, target_id, asset_set, pose_config)
    if not held.ok:
        return outcome, "failed_in_cup"
    outcome = _with_grasp(outcome, held.matrix, _tcp(task))  # the cup where it is now stands for the seal
    if not held.in_doubt:
        return outcome, held.appearance
    if not config.enabled:
        return outcome, "ambiguous"
    return _turn_and_look(planner, outcome, held, target_id, asset_set, pose_config, config)  # this view was seen: no look in place


def _lifted_fit(task, target_id: int, asset_set: str, config: PoseEstimationConfig) -> tuple[PoseEstimate, tuple]:
    """The held target's pose estimate from a new top-camera frame, and that frame as a fit takes it: the
    target's (N, 3) world points, metres, their (N, 3) rgb, and the (3,) camera centre."""
    frame = CameraFrame.capture(task)
    view = _held_view(frame, target_id)
    return estimate_pose(view[0], task.model_ids[task.target_index], asset_set, config, view[2], view[1]), view


def _held_view(frame: CameraFrame, target_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A top-camera ``frame`` of the held target as a fit takes it: its (N, 3) world points, metres, their
    (N, 3) rgb, and the (3,) camera centre."""
    return *seen_points(frame, target_id), camera_centre(frame.world_to_cam)


def _tcp(task) -> np.ndarray:
    return sim_pose_matrix(task.agent.tcp.pose)
