"""Rigid registration of a partial top-down cloud to an object model: the machinery behind
:mod:`aer.vision.pose_estimation` (camera-facing correspondences, PCA starting poses, ICP steps).

Poses are (4, 4) float64 homogeneous matrices mapping the model's canonical frame to the world, metres;
the table top is z = 0. Correspondences go observed -> model (each observed point to its nearest model
point that faces the camera), never the reverse, so the unseen side of the model costs nothing.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial import cKDTree

from aer_tasks.poses import rotvec_to_rotation

_NEIGHBOURS = 6
"""Nearest model samples searched for one that faces the camera."""


class Matcher:
    """Nearest camera-facing model point of each observed point (back-face test; self-occlusion ignored).

    One KD-tree over the model in its canonical frame (cached per model): observed points are brought into
    the model frame and matched to the nearest of their ``_NEIGHBOURS`` nearest samples whose posed normal
    points at the camera (the nearest one outright if none does).
    """

    def __init__(self, points: np.ndarray, normals: np.ndarray, tree: cKDTree, chroma: np.ndarray | None, camera_position: np.ndarray | None):
        """The model's (M, 3) samples, their (M, 3) outward normals, a KD-tree over the samples and their
        (M, 3) chromaticity (or None); ``camera_position`` (3,) world, metres, or None: far overhead."""
        self.points, self.normals, self.tree, self.chroma = points, normals, tree, chroma
        self.camera = None if camera_position is None else np.asarray(camera_position, np.float64)

    def match(self, observed: np.ndarray, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) distances, metres, and (N,) indices of the matched model samples for observed (N, 3) world."""
        rotation, translation = matrix[:3, :3], matrix[:3, 3]
        local = (observed - translation) @ rotation
        distance, index = self.tree.query(local, k=_NEIGHBOURS)
        if self.camera is None:
            to_camera = np.broadcast_to(rotation[2], (len(observed), 3))[:, None, :]
        else:
            to_camera = (self.camera - translation) @ rotation - self.points[index]
        facing = np.einsum("nkj,nkj->nk", self.normals[index], np.broadcast_to(to_camera, index.shape + (3,))) > 0
        first = np.where(facing.any(axis=1), facing.argmax(axis=1), 0)
        rows = np.arange(len(observed))
        return distance[rows, first], index[rows, first]


def pca_hypotheses(observed: np.ndarray, matcher: Matcher):
    """Yield a (4, 4) starting pose per proper matching of the clouds' principal axes (24 of them).

    The translation suits a view from above: the posed model's bounding-box centre over the observed xy
    centroid, and its top at the observed top (the top-most surface is the one the camera sees).
    """
    observed_axes = principal_axes(observed)
    model_axes = principal_axes(matcher.points)
    centroid_xy, top = observed[:, :2].mean(axis=0), observed[:, 2].max()
    low, high = matcher.points.min(axis=0), matcher.points.max(axis=0)
    corners = np.array(list(itertools.product(*zip(low, high))))  # (8, 3) bounding box of the model
    for order in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=2):
            flipped = observed_axes[:, order] * np.array([*signs, 1.0])
            if np.linalg.det(flipped) < 0:
                flipped[:, 2] *= -1
            rotation = flipped @ model_axes.T  # model principal axis k -> observed axis order[k]
            posed = corners @ rotation.T
            low, high = posed.min(axis=0), posed.max(axis=0)
            pose = np.eye(4)
            pose[:3, :3] = rotation
            pose[:3, 3] = [*(centroid_xy - (low[:2] + high[:2]) / 2), top - high[2]]
            yield pose


def principal_axes(points: np.ndarray) -> np.ndarray:
    """(3, 3) right-handed orthonormal columns: principal axes of ``points`` by decreasing variance."""
    centred = points - points.mean(axis=0)
    _, vectors = np.linalg.eigh(centred.T @ centred)
    axes = vectors[:, ::-1]
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    return axes


def icp(
    observed: np.ndarray, matcher: Matcher, start: np.ndarray, iterations: int, tolerance_m: float, point_weight: float
) -> np.ndarray:
    """ICP from ``start``, observed (N, 3) world -> camera-facing model; returns the (4, 4) model -> world pose.

    Each iteration matches every observed point to its nearest camera-facing model sample, takes one
    linearised least-squares step on point-to-plane residuals plus ``point_weight`` x point-to-point ones,
    then lifts the model out of the table if it dipped in. Point-to-plane removes the sampling noise along
    flat faces (fast convergence); the point-to-point term keeps a lone visible face from sliding. Stops
    when the mean distance changes by less than ``tolerance_m``.
    """
    matrix, previous = start, np.inf
    for _ in range(iterations):
        distance, index = matcher.match(observed, matrix)
        posed = matcher.points[index] @ matrix[:3, :3].T + matrix[:3, 3]
        normals = matcher.normals[index] @ matrix[:3, :3].T
        matrix = step(posed, normals, observed, point_weight) @ matrix
        matrix[2, 3] += max(below_table(matcher.points, matrix), 0.0)  # the object cannot be in the table
        mean = float(distance.mean())
        if abs(previous - mean) < tolerance_m:
            break
        previous = mean
    return matrix


def mean_square(matcher: Matcher, observed: np.ndarray, matrix: np.ndarray) -> float:
    """Mean squared distance of observed (N, 3) world points to the camera-facing model under ``matrix``, m^2."""
    return float(np.mean(matcher.match(observed, matrix)[0] ** 2))


def step(model: np.ndarray, normals: np.ndarray, observed: np.ndarray, point_weight: float) -> np.ndarray:
    """(4, 4) small rigid motion of the matched model points (N, 3) onto the observed (N, 3), world, metres.

    Linearised about the observed centroid: unknowns rotation vector w and translation t, residuals
    n . (q + w x q + t - p) per pair and ``point_weight`` (q + w x q + t - p).
    """
    centre = observed.mean(axis=0)
    q, p = model - centre, observed - centre
    n = len(q)
    plane = np.hstack([np.cross(q, normals), normals])
    skew = np.zeros((n, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = q[:, 2], -q[:, 1], q[:, 0]
    skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = -q[:, 2], q[:, 1], -q[:, 0]
    point = np.concatenate([skew, np.broadcast_to(np.eye(3), (n, 3, 3))], axis=2).reshape(3 * n, 6)  # w x q = -[q]x w
    a = np.vstack([plane, point_weight * point])
    b = np.concatenate([np.einsum("ij,ij->i", normals, p - q), point_weight * (p - q).reshape(-1)])
    x = np.linalg.lstsq(a, b, rcond=None)[0]
    rotation = rotvec_to_rotation(x[:3])
    step = np.eye(4)
    step[:3, :3], step[:3, 3] = rotation, centre + x[3:] - rotation @ centre
    return step


def below_table(model: np.ndarray, matrix: np.ndarray) -> float:
    """How far the posed model's lowest point lies below the table top (z = 0), metres (<= 0: above)."""
    return float(-(model @ matrix[2, :3] + matrix[2, 3]).min())
