"""The settle table: how each class comes to rest on an empty table when the cup releases it in each of
26 orientations. The place primitive's intermediate step reads it to choose a release whose settled pose
offers a top face from which the goal is reachable.

A table is simulated once per (class, asset set, release clearance) and cached on disk as
``aer_tasks.agent.cache_dir()/settle_<hash>.json``. Built in a fresh process by default, so that the
caller's episode never depends on whether the cache existed::

    python -m aer.skills.settle MODEL_ID ASSET_SET CLEARANCE_M

Frames: model frame of the class's canonical (upright) pose; world metres, table top z = 0.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aer_tasks.agent import cache_dir
from aer_tasks.objects import bbox_min_max
from aer_tasks.poses import rotation_aligning, rotation_to_quat, sim_pose_matrix

UP_DIRECTIONS = tuple(
    tuple(float(c) / np.sqrt(i * i + j * j + k * k) for c in (i, j, k))
    for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)
)
"""The 26 candidate release orientations, as the model-frame direction that points up at release: the
6 face normals, 12 edge and 8 corner directions of the bounding box (unit vectors)."""

RELEASE_XY = (0.5, 0.0)
"""Where the lone object is released on the empty table, world metres."""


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


def release_rotation(up_model: np.ndarray) -> np.ndarray:
    """(3, 3) model -> world rotation at yaw 0 that turns the model direction ``up_model`` (3,) to world +z."""
    up = np.asarray(up_model, np.float64) / np.linalg.norm(up_model)
    return rotation_aligning(up, [0.0, 0.0, 1.0])


def lowest_z(rotation: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Lowest z of the bounding box (corners ``lo``/``hi``, model frame) turned by ``rotation``, metres."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return float((corners @ rotation.T)[:, 2].min())


def settle_table(model_id: str, asset_set: str, clearance_m: float, env=None) -> SettleTable:
    """The cached :class:`SettleTable` of a class, released with its lowest point ``clearance_m`` metres
    above the table; built on ``env`` when given (it is reset), else in a fresh subprocess."""
    path = _cache_path(model_id, asset_set, clearance_m)
    if not path.is_file():
        if env is not None:
            _write(build_settle_table(env, model_id, clearance_m), path)
        else:
            args = [sys.executable, "-m", "aer.skills.settle", model_id, asset_set, repr(clearance_m)]
            subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
    data = json.loads(path.read_text())
    return SettleTable(
        data["model_id"], np.array(data["up_directions"]), np.array(data["settled_rotations"]), np.array(data["settled_offsets"])
    )


def build_settle_table(env, model_id: str, clearance_m: float, max_steps: int = 500) -> SettleTable:
    """Simulate releases of ``model_id`` in every :data:`UP_DIRECTIONS` orientation on ``env``'s empty table.

    Resets ``env`` (an ``AERClutter-v1`` env) to a scene holding only that object; each release puts its
    lowest point ``clearance_m`` above the table at :data:`RELEASE_XY`, at rest, and steps physics until
    it rests (at most ``max_steps`` physics steps).
    """
    task = env.unwrapped
    lo, hi = bbox_min_max(model_id, task.config.asset_set)
    env.reset(options={"scene": _lone_scene(model_id, task.config.asset_set, -lo[2])})
    obj, start_xy = task.objects[0], np.array(RELEASE_XY)
    rotations, offsets = [], []
    for up in UP_DIRECTIONS:
        rotation = release_rotation(np.array(up))
        position = np.array([*start_xy, clearance_m - lowest_z(rotation, lo, hi)])
        _set_actor_pose(obj, position, rotation)
        for step in range(max_steps):
            task.scene.step()
            if step % 5 == 4 and _at_rest(obj):
                break
        pose = sim_pose_matrix(obj.pose)
        rotations.append(pose[:3, :3])
        offsets.append(pose[:2, 3] - start_xy)
    return SettleTable(model_id, np.array(UP_DIRECTIONS), np.array(rotations), np.array(offsets))


def _write(table: SettleTable, path: Path) -> None:
    data = {
        "model_id": table.model_id,
        "up_directions": table.up_directions.tolist(),
        "settled_rotations": table.settled_rotations.tolist(),
        "settled_offsets": table.settled_offsets.tolist(),
    }
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")  # written whole, then renamed: readers never see half
    tmp.write_text(json.dumps(data))
    tmp.replace(path)


def _cache_path(model_id: str, asset_set: str, clearance_m: float) -> Path:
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
        "objects": [{"model_id": model_id, "pose": [*RELEASE_XY, float(z), 1.0, 0.0, 0.0, 0.0]}],
        "target_index": 0,
        "goal": {"xy": [0.30, -0.56], "yaw": 0.0},
    }


def _set_actor_pose(actor, position: np.ndarray, rotation: np.ndarray) -> None:
    import torch
    from mani_skill.utils.structs import Pose

    quat = rotation_to_quat(rotation)
    actor.set_pose(Pose.create_from_pq(p=torch.tensor(position, dtype=torch.float32), q=torch.tensor(quat, dtype=torch.float32)))
    actor.set_linear_velocity(torch.zeros(3))
    actor.set_angular_velocity(torch.zeros(3))


def _at_rest(actor) -> bool:
    return float(np.linalg.norm(actor.linear_velocity[0])) < 1e-2 and float(np.linalg.norm(actor.angular_velocity[0])) < 0.1


def main(argv: list[str]) -> None:
    """Build one settle table (``MODEL_ID ASSET_SET CLEARANCE_M``) into the cache, on a fresh env."""
    import gymnasium as gym

    import aer_tasks.envs

    model, assets, clearance = argv[0], argv[1], float(argv[2])
    env = gym.make(aer_tasks.envs.TASK_ID, asset_set=assets)
    settle_table(model, assets, clearance, env=env)
    env.close()


if __name__ == "__main__":
    main(sys.argv[1:])
