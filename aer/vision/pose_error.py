"""The error between two poses of an object, modulo the geometric symmetries of its class: how far a pose
estimate (:mod:`aer.vision.pose_estimation`) is from the truth, as the task's success test and a suction
grasp see it.

Poses are (4, 4) float64 homogeneous matrices mapping the model's canonical frame to the world, metres.
"""

from __future__ import annotations

import numpy as np

from aer_tasks.objects import CATALOGUE, AssetSet, yaw_symmetry


def symmetry_rotations(model_id: str, asset_set: AssetSet = "ycb") -> tuple[np.ndarray, bool]:
    """Rotations (K, 3, 3) of the canonical frame mapping the model's geometry onto itself, and whether
    it is also symmetric under every rotation about its z axis (a proxy cylinder).

    - box geometry (proxy boxes; the YCB cracker box, sugar box and wood block, whose meshes are boxes up to
      the print): identity and 180 deg about x, y and z; a square section (wood block) adds 90 deg about z;
    - proxy cylinder: any turn about z, and 180 deg about x (end over end);
    - the other YCB meshes (mustard bottle, pitcher, bleach cleanser, power drill): identity only, their
      spouts, handles and nozzles breaking every rotation; and 180 deg about z where the asset's mesh has
      that symmetry (:func:`aer_tasks.objects.yaw_symmetry`: the shared set's spoutless mustard bottle).

    Textures are ignored: the error measures geometry, which is what the task's success test and a suction
    grasp care about.
    """
    cls = CATALOGUE[model_id]
    is_box = cls.shape == "box" and (asset_set == "proxy" or model_id != "035_power_drill")
    flips = [np.diag(d) for d in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1])]
    if is_box:
        rotations = flips
        if cls.yaw_symmetry == 4:
            quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
            rotations = rotations + [quarter @ r for r in flips]
        return np.stack(rotations).astype(np.float64), False
    if asset_set == "proxy":  # cylinder
        return np.stack(flips[:2]).astype(np.float64), True
    if yaw_symmetry(model_id, asset_set) == 2:
        return np.stack([flips[0], flips[3]]).astype(np.float64), False  # identity, 180 deg about z
    return np.eye(3)[None], False


def pose_error(estimated: np.ndarray, true: np.ndarray, model_id: str, asset_set: AssetSet = "ycb") -> tuple[float, float]:
    """(translation_m, rotation_deg) between two (4, 4) model -> world poses, modulo the model's symmetries.

    Translation: distance between the two model origins (every symmetry fixes the origin, the centre of
    the model's bounding box), metres. Rotation: the smallest angle of ``R_true^T R_est S`` over the
    symmetries ``S`` of :func:`symmetry_rotations`, degrees in [0, 180]; for a proxy cylinder, the angle
    between the two axes (its turns about z cost nothing), folded by the end-over-end flip.
    """
    translation = float(np.linalg.norm(estimated[:3, 3] - true[:3, 3]))
    rotations, about_z = symmetry_rotations(model_id, asset_set)
    relative = true[:3, :3].T @ estimated[:3, :3]
    if about_z:
        cos = np.clip(abs(relative[2, 2]), -1.0, 1.0)
        return translation, float(np.degrees(np.arccos(cos)))
    traces = np.einsum("ij,kji->k", relative, rotations)
    cos = np.clip((traces.max() - 1.0) / 2.0, -1.0, 1.0)
    return translation, float(np.degrees(np.arccos(cos)))
