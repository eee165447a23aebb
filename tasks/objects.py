"""The object catalogue: the 7 YCB classes of the experiments and the two ways to build them.

- ``ycb``: the real meshes, from the YCB set the asset check found (ManiSkill's layout; either the full
  download or ``../shared/maniskill``), through ManiSkill's ``get_ycb_builder``.
- ``proxy``: a box or a cylinder of the same extents and mass per class; needs no files (quick tests).

Each model's canonical pose is its model frame: upright, +z up (ManiSkill's YCB frames stand upright).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np

AssetSet = Literal["ycb", "proxy"]


@dataclass(frozen=True)
class ObjectClass:
    """Proxy geometry and metadata of one class (numbers from the YCB set's ``info_pick_v0.json``)."""

    model_id: str
    extents: tuple[float, float, float]
    """Bounding-box size (x, y, z) in the canonical frame, metres."""
    mass: float
    """Mass, kg."""
    shape: Literal["box", "cylinder"]
    """Proxy primitive; a cylinder's axis is z and its diameter the larger of the x/y extents."""
    color: tuple[float, float, float]
    """RGB in [0, 1], the packaging's main colour."""
    yaw_symmetry: int
    """Rotations about the vertical axis that map the class's real object onto itself (2: a box turned by
    180 deg); the order a given asset set's mesh has is :func:`yaw_symmetry`."""


CATALOGUE: dict[str, ObjectClass] = {
    c.model_id: c
    for c in (
        ObjectClass("003_cracker_box", (0.0718, 0.1640, 0.2134), 0.411, "box", (0.80, 0.15, 0.12), 2),
        ObjectClass("004_sugar_box", (0.0452, 0.0929, 0.1763), 0.514, "box", (0.95, 0.85, 0.35), 2),
        ObjectClass("006_mustard_bottle", (0.0964, 0.0581, 0.1915), 0.603, "cylinder", (0.98, 0.85, 0.05), 1),
        ObjectClass("019_pitcher_base", (0.1887, 0.1331, 0.2424), 0.178, "cylinder", (0.20, 0.40, 0.85), 1),
        ObjectClass("021_bleach_cleanser", (0.0677, 0.1024, 0.2506), 1.131, "cylinder", (0.92, 0.92, 0.95), 1),
        ObjectClass("035_power_drill", (0.1634, 0.0513, 0.1887), 0.895, "box", (0.15, 0.55, 0.35), 1),
        ObjectClass("036_wood_block", (0.0855, 0.0855, 0.2000), 0.729, "box", (0.80, 0.62, 0.40), 4),
    )
}
"""The 7 classes of the pick-and-place experiments, keyed by YCB model id."""

DEFAULT_MODEL_IDS = tuple(CATALOGUE)
NON_TARGET_MODEL_IDS = ("036_wood_block",)
"""Classes never chosen as the target (as in ReorientBot)."""


def ycb_info(asset_dir: Path) -> dict:
    """ManiSkill's per-model metadata (``info_pick_v0.json``) under ``asset_dir`` (an ``MS_ASSET_DIR``)."""
    return _read_info(str(asset_dir))


@lru_cache(maxsize=4)
def _read_info(asset_dir: str) -> dict:
    return json.loads((Path(asset_dir) / "data/assets/mani_skill2_ycb/info_pick_v0.json").read_text())


def bbox_min_max(model_id: str, asset_set: AssetSet) -> tuple[np.ndarray, np.ndarray]:
    """(3,), (3,) float64: the model's bounding box in its canonical frame, metres (scale applied)."""
    if asset_set == "ycb":
        import mani_skill

        meta = ycb_info(Path(mani_skill.ASSET_DIR).parent)[model_id]
        scale = meta.get("scales", [1.0])[0]
        return np.asarray(meta["bbox"]["min"]) * scale, np.asarray(meta["bbox"]["max"]) * scale
    half = np.asarray(CATALOGUE[model_id].extents) / 2
    return -half, half


HALF_TURN_TOLERANCE_M = 0.003
"""A YCB mesh counts as symmetric under a half turn about its vertical axis when every surface sample,
so turned, lies within this of the mesh's surface, metres. Measured (200,000 samples, sampling noise about
0.3 mm): the mustard bottle of ``../shared/maniskill`` 1.6 mm (its mesh has no spout to tell front from
back, and one colour); the next closest class, the bleach bottle, 29 mm."""
_SYMMETRY_SAMPLES = 200_000
"""Surface samples of the half-turn test (the reference); every 10th, turned, is tested against them."""


def yaw_symmetry(model_id: str, asset_set: AssetSet) -> int:
    """Rotations about the model's vertical axis (z, through its bounding-box centre) that map this asset
    set's geometry of ``model_id`` onto itself: the catalogue's order, raised to 2 for a YCB mesh that a
    half turn maps onto itself within :data:`HALF_TURN_TOLERANCE_M` (the shared set's mustard bottle; the
    full download's, whose spout breaks the symmetry, keeps 1). The task's success test, the place's goal
    poses and the pose error all count these turns as the same pose."""
    order = CATALOGUE[model_id].yaw_symmetry
    if asset_set == "ycb" and order % 2 == 1 and _half_turn_deviation(model_id) <= HALF_TURN_TOLERANCE_M:
        return 2 * order
    return order


@lru_cache(maxsize=16)
def _half_turn_deviation(model_id: str) -> float:
    """Largest distance, metres, from the YCB mesh's surface samples turned by 180 deg about its z axis
    (through the bounding-box centre) to the nearest untouched sample."""
    import trimesh
    from scipy.spatial import cKDTree

    mesh = model_mesh(model_id, "ycb")
    samples = np.asarray(trimesh.sample.sample_surface(mesh, _SYMMETRY_SAMPLES, seed=0)[0], np.float64)
    lo, hi = bbox_min_max(model_id, "ycb")
    centre = (lo + hi) / 2
    turned = (samples[::10] - centre) * [-1.0, -1.0, 1.0] + centre
    return float(cKDTree(samples).query(turned)[0].max())


@lru_cache(maxsize=32)
def model_mesh(model_id: str, asset_set: AssetSet):
    """The model's surface as a ``trimesh.Trimesh`` in its canonical frame, metres: the YCB visual mesh
    (``textured.obj``, with its colours) scaled as ``info_pick_v0.json`` says, or the proxy primitive.
    Cached: treat it as read-only."""
    import trimesh

    if asset_set == "proxy":
        cls = CATALOGUE[model_id]
        if cls.shape == "box":
            return trimesh.creation.box(extents=cls.extents)
        return trimesh.creation.cylinder(radius=max(cls.extents[:2]) / 2, height=cls.extents[2], sections=64)
    import mani_skill  # MS_ASSET_DIR points at the YCB set: aer_tasks/__init__ set it before any import of mani_skill

    path = Path(mani_skill.ASSET_DIR) / "assets/mani_skill2_ycb/models" / model_id / "textured.obj"
    mesh = trimesh.load(path, force="mesh", process=False)
    low, high = bbox_min_max(model_id, asset_set)
    scale = (high - low) / np.maximum(mesh.bounds[1] - mesh.bounds[0], 1e-9)
    mesh.apply_scale(float(np.median(scale)))  # info_pick_v0's scale (1.0 for the 7 classes)
    return mesh


def build_object(scene, model_id: str, asset_set: AssetSet, name: str, initial_pose):
    """Build one dynamic actor of class ``model_id`` in the ManiSkill ``scene``; returns the Actor."""
    if asset_set == "ycb":
        from mani_skill.utils.building.actors.ycb import get_ycb_builder

        builder = get_ycb_builder(scene, model_id)
    else:
        builder = _proxy_builder(scene, CATALOGUE[model_id])
    builder.initial_pose = initial_pose
    return builder.build(name=name)


def _proxy_builder(scene, cls: ObjectClass):
    import sapien

    builder = scene.create_actor_builder()
    material = sapien.render.RenderMaterial(base_color=[*cls.color, 1.0])
    ex, ey, ez = cls.extents
    volume = ex * ey * ez
    if cls.shape == "box":
        half = [ex / 2, ey / 2, ez / 2]
        builder.add_box_collision(half_size=half, density=cls.mass / volume)
        builder.add_box_visual(half_size=half, material=material)
    else:
        radius, half_length = max(ex, ey) / 2, ez / 2
        density = cls.mass / (np.pi * radius**2 * ez)
        # SAPIEN's cylinder axis is x: turn it to z so the proxy stands upright in its canonical pose.
        axis_to_z = sapien.Pose(q=[np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0])
        builder.add_cylinder_collision(pose=axis_to_z, radius=radius, half_length=half_length, density=density)
        builder.add_cylinder_visual(pose=axis_to_z, radius=radius, half_length=half_length, material=material)
    return builder
