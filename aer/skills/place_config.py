"""The place primitive's settings: geometry, budgets and the perception of the intermediate step
(:mod:`aer.skills.place`), and of the second look at a held target in doubt (:mod:`aer.skills.second_look`). Kept apart from the primitive so configs can nest it without loading the simulator."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aer.config import check
from aer.skills.grasp import GraspConfig
from aer.vision.pose_estimation import PoseEstimationConfig
from aer_tasks.objects import bbox_min_max


@dataclass(frozen=True)
class SecondLookConfig:
    """Where and how the held target is shown to the camera when its estimate is in doubt, and when an
    estimate not in doubt is checked on the view after the lift."""

    enabled: bool = True
    """Look again at all (off: the place trusts the grasp-time estimate, rivals or not)."""
    look_xyz: tuple[float, float, float] = (0.55, 0.0, 0.40)
    """Where the object's centre is shown, world metres: under the camera (``layout.CAMERA_EYE``), high
    above any pile."""
    turns_deg: tuple[float, ...] = (60.0, -60.0, 90.0, -90.0)
    """Turns of the object tried for the view, degrees, about the world x and y axes and about the axis that
    turns the estimate into each rival."""
    max_views: int = 3
    """Turned views at most: a view that ties keeps only the tied hypotheses for the next one, and one where the
    arm hides the target (no points) is passed over."""
    min_difference_m: float = 0.008
    """A view is worth the motion when, for every pair of hypotheses, the surfaces they predict differ by at
    least this much at ``DIFFERENCE_PERCENTILE`` of the points (:func:`view_difference`), metres: a mustard
    bottle's front and back differ by little but its cap, which ICP cannot explain away (1.4 cm in profile,
    under 6 mm from above)."""
    check_after_lift: bool = True
    """Check an estimate not in doubt on the view after the lift (:func:`aer.skills.second_look.check_after_lift`):
    a top view of the pile can fit a box 90 deg off well and say nothing; and a box in doubt by colour only
    against that view's own estimate when no twin of its estimate agrees with it (all twins of a fit 90 deg
    off are 90 deg off)."""
    disagreement_deg: float = 15.0
    """The estimate made from the view after the lift disagrees with the grasp-time one when they are turned
    by more than this (degrees; the goal's tolerance) ..."""
    disagreement_m: float = 0.02
    """... or apart by more than this (metres; the goal's tolerance): then the two are contested on that view."""
    min_correction_deg: float = 45.0
    """A clear winner of that contest replaces the grasp-time estimate only when turned more than this from
    it, degrees: a first fit far off is a wrong twin-like fit (the wrong fits seen were 88-90 deg off), while
    two one-view fits 15-45 deg apart are as likely the lifted view's error; the turned look decides those."""
    refit_min_points: int = 500
    """An agreeing fit of the view after the lift replaces the grasp-time estimate only when it rests on at
    least this many points: held by its big face, a sugar box can show about 60 under the cup, and a fit on
    so few was centimetres off where the grasp-time estimate was not; the fits that replaced estimates
    1.5-10.1 deg off with ones within 0.12 deg rested on 1,000-3,700. A view of fewer points cannot correct a
    disagreeing estimate either: the turned look decides."""

    def __post_init__(self):
        check(self.refit_min_points >= 0, "refit_min_points", f"must be >= 0 points, got {self.refit_min_points}")
        check(self.disagreement_deg > 0, "disagreement_deg", f"must be > 0 degrees, got {self.disagreement_deg}")
        check(self.disagreement_m > 0, "disagreement_m", f"must be > 0 metres, got {self.disagreement_m}")
        check(self.disagreement_deg <= self.min_correction_deg <= 180, "min_correction_deg",
              f"must be in [disagreement_deg, 180] degrees, got {self.min_correction_deg}")
        check(len(self.look_xyz) == 3 and self.look_xyz[2] > 0.1, "look_xyz", f"must be (x, y, z) with z > 0.1 m, got {self.look_xyz}")
        check(all(0 < abs(t) <= 180 for t in self.turns_deg), "turns_deg", f"turns must be in (0, 180] degrees, got {self.turns_deg}")
        check(self.max_views >= 1, "max_views", f"must be at least 1, got {self.max_views}")
        check(self.min_difference_m > 0, "min_difference_m", f"must be > 0 metres, got {self.min_difference_m}")


@dataclass(frozen=True)
class RegraspSettings:
    """What the regrasp after an intermediate release reuses of the episode's first pick, so that one value
    has one place (``EpisodeConfig.regrasp`` builds it from ``episode.grasp``, ``episode.pose_estimation`` and
    ``episode.second_look``); not a config node of its own."""

    grasp: GraspConfig = field(default_factory=GraspConfig)
    """How the released target is grasped again."""
    pose_estimation: PoseEstimationConfig = field(default_factory=PoseEstimationConfig)
    """How the settled target's pose is estimated before the regrasp."""
    second_look: SecondLookConfig = field(default_factory=SecondLookConfig)
    """How the regrasped target is looked at again when that estimate is in doubt."""


@dataclass(frozen=True)
class PlaceConfig:
    """Geometry, budgets and perception of the place primitive."""

    approach_m: float = 0.06
    """Height of the pre-place (and pre-release) pose above the release pose; the last part is straight, metres."""
    release_clearance_m: float = 0.005
    """Gap between the object's lowest point and the table when the cup releases it at the goal, metres."""
    intermediate_clearance_m: float = 0.01
    """The same gap when releasing at the intermediate pose (the settle table is simulated with it), metres."""
    higher_release_clearances_m: tuple[float, ...] = (0.05, 0.09)
    """Gaps tried in turn, each with its own settle table, when no intermediate release at
    ``intermediate_clearance_m`` was made: a box held by a side face and released standing has the hand
    beside it, below the cup, and low down the hand meets the table (where none of 60 releases had IK at
    1 cm, 12 had at 5 cm and 28 at 10 cm), metres."""
    release_reach_m: float = 0.01
    """The cup lets go only within this distance of its release pose, metres; an arm stopped further off (a
    link on another object) lifts back and tries the next candidate: a sugar box let go 6 cm above the
    goal fell over."""
    carry_clearance_m: float = 0.05
    """Before the first carrying plan, the held object is raised until its lowest point (under the grasp
    estimate) is this high above the table, metres: a grasp whose straight lift fell short leaves it low,
    and a carrying path planned from there skims the table (a bleach bottle lifted 5 cm of 10 was knocked
    out of the cup on the table)."""
    retreat_m: float = 0.06
    """Straight retreat of the cup along its own axis, away from the released object, metres."""
    lift_m: float = 0.10
    """Straight lift after the retreat, metres."""
    goal_yaw_offsets_deg: tuple[float, ...] = (0.0, -5.0, 5.0, -10.0, 10.0)
    """Goal yaws tried around each symmetric equivalent of the goal yaw (within the task's 15 deg), degrees,
    nearest first: what an offset spends of the 15 deg, the estimate and the settling cannot (a drill
    estimated 10 deg off and released at 10 deg was placed 19.3 deg off)."""
    settle_steps: int = 30
    """Control steps held after a release for the object to come to rest (20 Hz: 1.5 s)."""
    max_intermediate_tries: int = 2
    """Intermediate releases tried at most before giving up."""
    max_ik_candidates: int = 60
    """IK checks spent at most on intermediate release candidates per try."""
    spot_step_m: float = 0.04
    """Grid step of the release spots searched on the table, metres."""
    spot_reach_m: tuple[float, float] = (0.45, 0.68)
    """Horizontal distance from the robot base a release spot lies in, metres (a vertical cup reaches the table
    up to ~0.75 m, a held object's release a little less). Nearer, a box held by its base with the cup
    horizontal reaches back to the arm's own links: at a spot 0.445 m out the arm stalled against it, 30 cm
    from its plan, and let the box fall behind the robot."""
    goal_clearance_m: float = 0.15
    """A release spot stays this far from the goal, metres (the object must not block its own place)."""
    max_spots: int = 8
    """Free spots tried at most, best first, each at least ``spot_spacing_m`` from the ones before."""
    spot_spacing_m: float = 0.10
    """Least distance between two spots tried, metres (so that a failed try is not repeated next door)."""
    free_radius_m: float = 0.13
    """A spot is free when no obstacle point higher than 1 cm lies within this distance of it, metres (the
    camera's cloud, target and robot excluded: the free table the heightmap shows), or within half the
    held object's longest side plus ``free_margin_m`` when that is less."""
    free_margin_m: float = 0.02
    """Margin around half the held object's longest side, metres. A mustard bottle needs 11.5 cm, a sugar box
    10.8 cm: 13 cm for every class found no spot on 3 of 100 validation piles."""
    upright_tolerance_deg: float = 15.0
    """A settled pose counts as standing on a given face when its up axis is within this angle of it, degrees."""
    carry_attached_box: bool = True
    """Check the carried object (its bounding box attached to the TCP) for collisions while planning."""
    regrasp_attempts: int = 2
    """Looks and grasps of the released target before the intermediate step fails."""

    def spot_radius_m(self, model_id: str, asset_set: str) -> float:
        """Radius of the free table a release of ``model_id`` needs around its spot, metres."""
        lo, hi = bbox_min_max(model_id, asset_set)
        return min(self.free_radius_m, float(np.max(hi - lo)) / 2 + self.free_margin_m)

    def __post_init__(self):
        for key in ("approach_m", "retreat_m", "lift_m", "free_radius_m"):
            check(0 < getattr(self, key) <= 0.5, key, f"must be in (0, 0.5] m, got {getattr(self, key)}")
        for key in ("release_clearance_m", "intermediate_clearance_m", "carry_clearance_m"):
            check(0 <= getattr(self, key) <= 0.1, key, f"must be in [0, 0.1] m, got {getattr(self, key)}")
        check(
            all(self.intermediate_clearance_m < c <= 0.15 for c in self.higher_release_clearances_m),
            "higher_release_clearances_m",
            f"each must be in (intermediate_clearance_m={self.intermediate_clearance_m}, 0.15] m, got {self.higher_release_clearances_m}",
        )
        check(len(self.goal_yaw_offsets_deg) >= 1, "goal_yaw_offsets_deg", "must hold at least one offset")
        check(all(abs(v) < 15 for v in self.goal_yaw_offsets_deg), "goal_yaw_offsets_deg", "must lie within (-15, 15) deg")
        check(self.settle_steps >= 1, "settle_steps", "must be >= 1")
        check(0 < self.release_reach_m <= 0.05, "release_reach_m", f"must be in (0, 0.05] m, got {self.release_reach_m}")
        check(self.max_intermediate_tries >= 0, "max_intermediate_tries", "must be >= 0")
        check(self.regrasp_attempts >= 1, "regrasp_attempts", "must be >= 1")
        check(self.max_ik_candidates >= 1, "max_ik_candidates", "must be >= 1")
        check(0 < self.spot_step_m <= 0.2, "spot_step_m", f"must be in (0, 0.2] m, got {self.spot_step_m}")
        check(0 <= self.spot_reach_m[0] < self.spot_reach_m[1], "spot_reach_m", f"must be (near, far) with near < far, got {self.spot_reach_m}")
        check(self.goal_clearance_m >= 0 and self.spot_spacing_m >= 0 and self.free_margin_m >= 0, "goal_clearance_m", "clearances must be >= 0")
        check(self.max_spots >= 1, "max_spots", "must be >= 1")
        check(0 < self.upright_tolerance_deg < 90, "upright_tolerance_deg", "must be in (0, 90) deg")
