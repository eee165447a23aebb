"""Target pose estimation: the segmented top-camera point cloud registered against the object's model.

This module owns the 6-DoF pose of the target as the method perceives it:

- the model's surface samples in its canonical frame (YCB mesh or proxy primitive), cached per class;
- the estimator: principal axes of the observed partial cloud against the model's (every proper axis
  permutation and sign, 24 hypotheses), each refined by a few ICP steps against the part of the model
  that faces the camera (point-to-point dominated: wide basin), the best few refined to convergence
  (point-to-plane dominated: no sampling noise) and the lowest-RMSE one kept; a pose that puts the object
  into the table (z < 0) is lifted out of it at every ICP step;
- up or down by colour: the estimate's geometric twins (the class's symmetries) are told apart by the
  observed RGB against the model's colours (:mod:`aer.vision.appearance`);
- the ``oracle`` alternative (the simulator's true pose) behind the same config.

The error of an estimate, modulo each class's symmetries, is :mod:`aer.vision.pose_error`.

The observed cloud is a partial, top-down view: correspondences go observed -> model (each observed point
to its nearest model point that faces the camera), never the reverse, so the unseen side of the model costs
nothing. All poses are (4, 4) float64 homogeneous matrices mapping the model's canonical frame to the world,
metres; the table top is z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from aer.config import check
from aer.vision.appearance import Verdict, choose_twin, chromaticity, face_colours, has_colour_cue
from aer.vision.heightmap import CameraFrame, depth_to_world
from aer.vision.pose_error import pose_error, symmetry_rotations
from aer.vision.registration import Matcher, icp, mean_square, pca_hypotheses
from aer_tasks.objects import AssetSet, model_mesh

__all__ = [
    "PoseEstimate",
    "PoseEstimationConfig",
    "seen_points",
    "choose_among",
    "estimate_pose",
    "model_chromaticity",
    "model_normals",
    "camera_centre",
    "model_points",
    "target_pose",
    "twin_closest_to",
]

_MODEL_SEED = 0
"""Seed of the model's surface sampling and of the observed-cloud subsampling (estimates are repeatable)."""
_COARSE_POINT_WEIGHT = 1.0
"""Weight of point-to-point against point-to-plane residuals while ranking hypotheses (wide basin)."""
_FINE_POINT_WEIGHT = 0.05
"""The same weight in the refinement: mostly point-to-plane, free of the model's sampling noise."""


@dataclass(frozen=True)
class PoseEstimationConfig:
    """How the target's pose is obtained: registered from the point cloud, or read from the simulator."""

    method: Literal["icp", "oracle"] = "icp"
    """'icp': PCA hypotheses refined by ICP on the segmented cloud; 'oracle': the simulator's true pose."""
    model_point_count: int = 5000
    """Surface samples of the model, area-uniform, in its canonical frame."""
    max_points: int = 300
    """Observed points kept (uniform random subsample) for the refinement of the best hypotheses."""
    hypothesis_points: int = 100
    """Observed points kept while scoring the 24 PCA hypotheses (a subset of ``max_points``)."""
    hypothesis_iterations: int = 3
    """ICP iterations per PCA hypothesis before they are ranked."""
    candidates: int = 24
    """Best-ranked hypotheses refined on ``max_points``; the one with the lowest RMSE is the estimate. 24
    refines them all: the coarse ranking (3 ICP steps on 100 points) drops the right fit of a pitcher
    lying on its side (ranked 19th), which 12 then turned end over end and 24 found
    (``studies/pose_flips/report.md``); with 3, a sugar box on a narrow side came out 45-80 deg off."""
    refine_iterations: int = 25
    """ICP iterations per refined candidate (stops earlier once the step is below ``tolerance_m``)."""
    tolerance_m: float = 1.0e-5
    """ICP stops when the mean correspondence distance changes by less than this, metres."""
    min_points: int = 30
    """Fewer visible target points than this: the estimate is flagged as failed (``ok=False``)."""
    inlier_threshold_m: float = 0.005
    """An observed point within this distance of the registered model is an inlier, metres."""
    max_rmse_m: float = 0.01
    """An estimate whose RMSE exceeds this is flagged as failed (``ok=False``), metres."""
    twin_tolerance: float = 1.5
    """A geometric twin of the estimate (turned by a symmetry of its class) is a candidate for the colour
    test when its mean squared distance is at most this times the best twin's plus (1 mm)^2."""
    appearance_margin: float = 0.005
    """The colour test's winner must beat every different-looking twin by this much mean squared
    chromaticity error (:mod:`aer.vision.appearance`; the wrong twin of a cracker box standing on its top costs 0.029)."""
    rival_deg: float = 30.0
    """A refined fit turned more than this from the estimate (modulo the class's symmetries), degrees, whose
    mean squared distance passes ``twin_tolerance`` is a rival (``PoseEstimate.rivals``): depth alone
    cannot choose. A pitcher lying on its side fits within 0.1 mm RMSE turned end over end."""
    max_rivals: int = 3
    """Rivals kept at most (the best-fitting, each turned more than ``rival_deg`` from the others)."""

    def __post_init__(self):
        check(self.method in ("icp", "oracle"), "method", f"must be 'icp' or 'oracle', got {self.method!r}")
        check(self.model_point_count >= 100, "model_point_count", f"must be at least 100, got {self.model_point_count}")
        check(self.max_points >= 10, "max_points", f"must be at least 10, got {self.max_points}")
        check(
            10 <= self.hypothesis_points <= self.max_points,
            "hypothesis_points",
            f"must be in [10, max_points={self.max_points}], got {self.hypothesis_points}",
        )
        check(self.hypothesis_iterations >= 1, "hypothesis_iterations", f"must be at least 1, got {self.hypothesis_iterations}")
        check(1 <= self.candidates <= 24, "candidates", f"must be in [1, 24] (the PCA hypotheses), got {self.candidates}")
        check(self.refine_iterations >= 1, "refine_iterations", f"must be at least 1, got {self.refine_iterations}")
        check(self.tolerance_m > 0, "tolerance_m", f"must be > 0, got {self.tolerance_m}")
        check(self.min_points >= 6, "min_points", f"must be at least 6 (a rigid fit needs 3), got {self.min_points}")
        check(self.inlier_threshold_m > 0, "inlier_threshold_m", f"must be > 0, got {self.inlier_threshold_m}")
        check(self.max_rmse_m > 0, "max_rmse_m", f"must be > 0, got {self.max_rmse_m}")
        check(self.twin_tolerance >= 1, "twin_tolerance", f"must be >= 1, got {self.twin_tolerance}")
        check(self.appearance_margin > 0, "appearance_margin", f"must be > 0, got {self.appearance_margin}")
        check(0 < self.rival_deg < 180, "rival_deg", f"must be in (0, 180) degrees, got {self.rival_deg}")
        check(self.max_rivals >= 0, "max_rivals", f"must be >= 0, got {self.max_rivals}")


@dataclass(frozen=True)
class PoseEstimate:
    """One pose estimate of an object; a failed one (``ok=False``) is an outcome, not an error."""

    matrix: np.ndarray
    """(4, 4) float64 model -> world, metres; all NaN when no pose could be fitted."""
    ok: bool
    """False when too few points were visible or the fit is poor; ``reason`` says which."""
    reason: str
    """Why the estimate failed; empty when ``ok``."""
    method: str
    """'icp' or 'oracle'."""
    num_points: int
    """Visible target points the estimate was made from (before subsampling)."""
    rmse_m: float
    """Root mean square distance of the observed points to the registered model, metres (NaN if none)."""
    inlier_fraction: float
    """Fraction of observed points within ``inlier_threshold_m`` of the registered model, in [0, 1]."""
    appearance: Verdict = "none"
    """How colour decided among the geometric twins ('resolved', 'ambiguous': look again, 'none')."""
    rivals: tuple[np.ndarray, ...] = ()
    """(4, 4) fits about as good as ``matrix`` but turned more than ``rival_deg`` from it, best first: the
    view cannot tell them apart (look again from another side, :mod:`aer.skills.second_look`)."""

    @property
    def in_doubt(self) -> bool:
        """Whether another view should decide: rival fits, or twins whose colours did not tell them apart."""
        return self.ok and (bool(self.rivals) or self.appearance == "ambiguous")


# ---------------------------------------------------------------- models
def model_points(model_id: str, asset_set: AssetSet, count: int = 2000) -> np.ndarray:
    """(count, 3) float64 area-uniform surface samples of the model in its canonical frame, metres (cached)."""
    return _model_samples(model_id, asset_set, count)[0]


def model_normals(model_id: str, asset_set: AssetSet, count: int = 2000) -> np.ndarray:
    """(count, 3) float64 outward unit normals at :func:`model_points` (same order), canonical frame."""
    return _model_samples(model_id, asset_set, count)[1]


def model_chromaticity(model_id: str, asset_set: AssetSet, count: int = 2000) -> np.ndarray | None:
    """(count, 3) float64 chromaticity at :func:`model_points` (same order), or None for a model without colours."""
    return _model_samples(model_id, asset_set, count)[3]


@lru_cache(maxsize=32)
def _model_samples(model_id: str, asset_set: AssetSet, count: int) -> tuple[np.ndarray, np.ndarray, cKDTree, np.ndarray | None]:
    """Surface samples (count, 3), their outward normals (count, 3), a KD-tree over the samples and their
    (count, 3) chromaticity (None for a model without colours)."""
    mesh = model_mesh(model_id, asset_set)
    points, faces = trimesh.sample.sample_surface_even(mesh, count, seed=_MODEL_SEED)
    if len(points) < count:  # the even sampler may return fewer; top up with plain area-uniform samples
        extra, extra_faces = trimesh.sample.sample_surface(mesh, count - len(points), seed=_MODEL_SEED)
        points, faces = np.concatenate([points, extra]), np.concatenate([faces, extra_faces])
    points, normals = np.asarray(points, np.float64), np.asarray(mesh.face_normals[faces], np.float64)
    colours = face_colours(mesh)
    chroma = None if colours is None else chromaticity(colours[faces])
    for array in (points, normals, chroma):
        if array is not None:
            array.setflags(write=False)
    return points, normals, cKDTree(points), chroma


# ---------------------------------------------------------------- estimation
def estimate_pose(
    points_world: np.ndarray,
    model_id: str,
    asset_set: AssetSet,
    config: PoseEstimationConfig = PoseEstimationConfig(),
    camera_position: np.ndarray | None = None,
    colours: np.ndarray | None = None,
) -> PoseEstimate:
    """Register the model to an observed partial cloud of one object.

    ``points_world``: (N, 3) world points of the object's visible surface, metres. ``camera_position``:
    (3,) world position of the camera the points were seen from, metres; None means far overhead (only
    upward-facing model surface is matched). ``colours``: (N, 3) rgb of the same points (any scale), for
    choosing between geometric twins (up or down); None: geometry only. Returns an estimate flagged ``ok=False`` (never raises) when
    fewer than ``config.min_points`` points are given or the best fit's RMSE exceeds ``config.max_rmse_m``.
    """
    return _register(points_world, None, model_id, asset_set, config, camera_position, colours)


def choose_among(
    points_world: np.ndarray,
    hypotheses: list[np.ndarray],
    model_id: str,
    asset_set: AssetSet,
    config: PoseEstimationConfig = PoseEstimationConfig(),
    camera_position: np.ndarray | None = None,
    colours: np.ndarray | None = None,
) -> PoseEstimate:
    """The estimate from a new view of an object whose pose is one of ``hypotheses`` (each (4, 4) model ->
    world, where that hypothesis puts the object now): each refined by ICP on this view, the best kept,
    then colour and rivals as in :func:`estimate_pose` (same arguments)."""
    return _register(points_world, list(hypotheses), model_id, asset_set, config, camera_position, colours)


def _register(
    points_world: np.ndarray, hypotheses: list[np.ndarray] | None, model_id: str, asset_set: AssetSet, config: PoseEstimationConfig,
    camera_position: np.ndarray | None, colours: np.ndarray | None,
) -> PoseEstimate:
    """:func:`estimate_pose` (``hypotheses`` None: the best ``candidates`` of the 24 PCA starts, ranked after
    a few ICP steps on ``hypothesis_points``) or :func:`choose_among` (the given starts)."""
    points_world = np.asarray(points_world, np.float64).reshape(-1, 3)
    if len(points_world) < config.min_points:
        return _failed(len(points_world), f"{len(points_world)} visible points, fewer than min_points={config.min_points}")
    kept = np.random.default_rng(_MODEL_SEED).permutation(len(points_world))[: config.max_points]
    observed = points_world[kept]
    matcher = Matcher(*_model_samples(model_id, asset_set, config.model_point_count), camera_position)
    if hypotheses is None:
        few = observed[: config.hypothesis_points]
        coarse = [
            icp(few, matcher, start, config.hypothesis_iterations, config.tolerance_m, _COARSE_POINT_WEIGHT)
            for start in pca_hypotheses(observed, matcher)
        ]
        coarse.sort(key=lambda fit: mean_square(matcher, few, fit))
        hypotheses = coarse[: config.candidates]
    colours = None if colours is None else np.asarray(colours)[kept]
    return _best_refined(observed, colours, hypotheses, matcher, len(points_world), model_id, asset_set, config)


def _best_refined(
    observed: np.ndarray, colours: np.ndarray | None, starts: list[np.ndarray], matcher: Matcher, num_points: int, model_id: str,
    asset_set: AssetSet, config: PoseEstimationConfig,
) -> PoseEstimate:
    """Refine each of ``starts`` on ``observed`` (N, 3), keep the lowest mean squared distance, choose its
    twin by ``colours`` (N, 3) and list its rivals."""
    refined = [icp(observed, matcher, start, config.refine_iterations, config.tolerance_m, _FINE_POINT_WEIGHT) for start in starts]
    scores = np.array([mean_square(matcher, observed, fit) for fit in refined])
    order = np.argsort(scores, kind="stable")
    matrix = refined[order[0]]
    rivals = _rivals([refined[i] for i in order], scores[order], model_id, asset_set, config)
    appearance: Verdict = "none"
    if colours is not None and has_colour_cue(matcher.chroma):
        matrix, appearance = _by_appearance(matrix, rivals, observed, colours, matcher, model_id, asset_set, config)
        rivals = () if appearance == "resolved" else rivals
    distances = matcher.match(observed, matrix)[0]
    rmse = float(np.sqrt(np.mean(distances**2)))
    ok = rmse <= config.max_rmse_m
    return PoseEstimate(
        matrix=matrix,
        ok=ok,
        reason="" if ok else f"fit RMSE {rmse * 1e3:.1f} mm exceeds max_rmse_m={config.max_rmse_m}",
        method="icp",
        num_points=num_points,
        rmse_m=rmse,
        inlier_fraction=float(np.mean(distances <= config.inlier_threshold_m)),
        appearance=appearance,
        rivals=rivals if ok else (),
    )


def _rivals(fits: list[np.ndarray], scores: np.ndarray, model_id: str, asset_set: AssetSet, config: PoseEstimationConfig) -> tuple[np.ndarray, ...]:
    """Of ``fits`` sorted by their mean squared distances ``scores``, the ones after the first within
    ``twin_tolerance`` of it and turned more than ``rival_deg`` from it and from every rival kept before."""
    kept: list[np.ndarray] = []
    for fit, score in zip(fits[1:], scores[1:]):
        if len(kept) >= config.max_rivals or score > config.twin_tolerance * scores[0] + 1e-6:
            break
        if all(pose_error(fit, other, model_id, asset_set)[1] > config.rival_deg for other in [fits[0], *kept]):
            kept.append(fit)
    return tuple(kept)


def _by_appearance(
    matrix: np.ndarray, rivals: tuple[np.ndarray, ...], observed: np.ndarray, colours: np.ndarray, matcher: Matcher, model_id: str,
    asset_set: AssetSet, config: PoseEstimationConfig,
) -> tuple[np.ndarray, Verdict]:
    """Among ``matrix``'s geometric twins (turned by a symmetry of the class) and its ``rivals``, the one
    that the observed ``colours`` (N, 3) of ``observed`` (N, 3) support
    (:func:`aer.vision.appearance.choose_twin`), refined by ICP when it is not ``matrix`` itself, and the
    verdict ('resolved': colour told every plausible candidate apart)."""
    candidates = geometric_twins(matrix, model_id, asset_set) + list(rivals)
    errors = np.array([mean_square(matcher, observed, c) for c in candidates])
    plausible = [i for i in range(len(candidates)) if errors[i] <= config.twin_tolerance * errors.min() + 1e-6]
    predicted = [matcher.chroma[matcher.match(observed, candidates[i])[1]] for i in plausible]
    geometric = int(np.argmin(errors[plausible]))
    choice = choose_twin(predicted, chromaticity(colours), geometric, config.appearance_margin)
    chosen = plausible[choice.index]
    if chosen == 0:
        return matrix, choice.verdict
    return icp(observed, matcher, candidates[chosen], config.refine_iterations, config.tolerance_m, _FINE_POINT_WEIGHT), choice.verdict


def target_pose(
    config: PoseEstimationConfig,
    frame: CameraFrame,
    target_seg_id: int,
    model_id: str,
    asset_set: AssetSet,
    true_pose: np.ndarray | None = None,
) -> PoseEstimate:
    """The target's pose from one camera frame: its pixels (segmentation == ``target_seg_id``, depth > 0)
    deprojected and registered (``method='icp'``), or ``true_pose`` (4, 4) itself (``method='oracle'``).

    Raises ``ValueError`` if the oracle is asked for without a true pose; a target with too few visible
    points gives an estimate flagged ``ok=False``.
    """
    points, colours = seen_points(frame, target_seg_id)
    if config.method == "oracle":
        if true_pose is None:
            raise ValueError("pose estimation method 'oracle' needs the simulator's true pose (true_pose=None given)")
        matrix = np.asarray(true_pose, np.float64).reshape(4, 4)
        return PoseEstimate(matrix, True, "", "oracle", len(points), 0.0, 1.0)
    return estimate_pose(points, model_id, asset_set, config, camera_position=camera_centre(frame.world_to_cam), colours=colours)


def seen_points(frame: CameraFrame, seg_id: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) world points, metres, and (N, 3) rgb of the pixels of segmentation id ``seg_id`` with depth."""
    mask = (frame.segmentation == seg_id) & (frame.depth_m > 0)
    return depth_to_world(frame.depth_m, frame.intrinsic, frame.world_to_cam)[mask], frame.rgb[mask]


def geometric_twins(matrix: np.ndarray, model_id: str, asset_set: AssetSet) -> list[np.ndarray]:
    """(4, 4) poses that put the class's geometry where ``matrix`` does: ``matrix`` turned by each of its
    symmetry rotations in the model frame (:func:`aer.vision.pose_error.symmetry_rotations`), identity first."""
    twins = []
    for rotation in symmetry_rotations(model_id, asset_set)[0]:
        twin = matrix.copy()
        twin[:3, :3] = matrix[:3, :3] @ rotation
        twins.append(twin)
    return twins


def twin_closest_to(matrix: np.ndarray, reference: np.ndarray, model_id: str, asset_set: AssetSet) -> np.ndarray:
    """The twin of ``matrix`` (4, 4) (turned by a symmetry of the class's geometry) whose rotation is closest
    to ``reference`` (4, 4)'s: e.g. a second look, after lifting, decides an ambiguous up or down."""
    twins = geometric_twins(matrix, model_id, asset_set)
    return max(twins, key=lambda t: float(np.trace(reference[:3, :3].T @ t[:3, :3])))


def camera_centre(world_to_cam: np.ndarray) -> np.ndarray:
    """(3,) camera centre in the world, metres, from a (3, 4) or (4, 4) world -> camera extrinsic."""
    rotation, translation = world_to_cam[:3, :3], world_to_cam[:3, 3]
    return -rotation.T @ translation


def _failed(num_points: int, reason: str) -> PoseEstimate:
    return PoseEstimate(np.full((4, 4), np.nan), False, reason, "icp", num_points, float("nan"), 0.0)
