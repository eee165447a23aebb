"""Scene files: a settled clutter scene as JSON, so any scene can be saved and replayed exactly.

Format (version 1)::

    {
      "format": "ae-reorient-scene",
      "version": 1,
      "asset_set": "ycb",                 # or "proxy"
      "seed": 7,                          # the reset seed that made it (null when hand-made)
      "objects": [                        # in build order; poses are settled world poses
        {"model_id": "003_cracker_box", "pose": [x, y, z, qw, qx, qy, qz]},
        ...
      ],
      "target_index": 3,                  # index into objects; never a wood block
      "goal": {"xy": [0.30, 0.36], "yaw": 0.0},   # metres, radians
      "target_visibility": 0.12           # optional, informational
    }

Positions are metres in the world frame of ``aer_tasks.layout``; quaternions are (w, x, y, z).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aer_tasks.layout import in_workspace
from aer_tasks.objects import CATALOGUE, NON_TARGET_MODEL_IDS

FORMAT = "ae-reorient-scene"
VERSION = 1
_REQUIRED = ("format", "version", "asset_set", "objects", "target_index", "goal")


class SceneFileError(ValueError):
    """A scene file is unreadable or invalid; the message names the file and the field."""


@dataclass(frozen=True)
class SceneSpec:
    """One settled scene: what to build and where everything rests."""

    model_ids: tuple[str, ...]
    """YCB model id of each object, in build order."""
    poses: np.ndarray
    """(N, 7) float64 settled world poses [x, y, z, qw, qx, qy, qz], metres."""
    target_index: int
    """Index of the target object in ``model_ids``."""
    goal_xy: tuple[float, float]
    """Goal spot on the table, metres."""
    goal_yaw: float
    """Goal rotation about the vertical axis from the canonical upright pose, radians."""
    asset_set: str = "ycb"
    """'ycb' (meshes) or 'proxy' (boxes and cylinders)."""
    seed: int | None = None
    """Reset seed that produced the scene, if any."""
    target_visibility: float | None = None
    """Target visibility when saved (informational)."""

    def to_json(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "asset_set": self.asset_set,
            "seed": self.seed,
            "objects": [
                {"model_id": m, "pose": [round(float(v), 9) for v in p]} for m, p in zip(self.model_ids, self.poses)
            ],
            "target_index": self.target_index,
            "goal": {"xy": [float(v) for v in self.goal_xy], "yaw": float(self.goal_yaw)},
            "target_visibility": None if self.target_visibility is None else float(self.target_visibility),
        }


def save_scene(spec: SceneSpec, path: str | Path) -> Path:
    """Write ``spec`` as JSON (temp file then rename, so a crash never leaves half a file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(spec.to_json(), indent=1))
    tmp.replace(path)
    return path


def load_scene(source: str | Path | dict) -> SceneSpec:
    """Read and validate a scene file (path) or an already-parsed dict; raises :class:`SceneFileError`."""
    name = "scene dict"
    if not isinstance(source, dict):
        name = str(source)
        try:
            source = json.loads(Path(source).read_text())
        except FileNotFoundError:
            raise SceneFileError(f"scene file {name} does not exist") from None
        except (OSError, json.JSONDecodeError) as err:
            raise SceneFileError(f"scene file {name} is not readable JSON: {err}") from None
    return parse_scene(source, name)


def parse_scene(data: dict, name: str) -> SceneSpec:
    """Validate the parsed JSON ``data`` of the scene ``name`` and build a :class:`SceneSpec`."""

    def fail(msg: str) -> SceneFileError:
        return SceneFileError(f"scene file {name}: {msg}")

    if not isinstance(data, dict):
        raise fail("must hold a JSON object")
    for key in _REQUIRED:
        if key not in data:
            raise fail(f"missing field '{key}'")
    if data["format"] != FORMAT or data["version"] != VERSION:
        raise fail(f"'format'/'version' must be '{FORMAT}'/{VERSION}, got {data['format']!r}/{data['version']!r}")
    if data["asset_set"] not in ("ycb", "proxy"):
        raise fail(f"'asset_set' must be 'ycb' or 'proxy', got {data['asset_set']!r}")
    objects = data["objects"]
    if not isinstance(objects, list) or not objects:
        raise fail("'objects' must be a non-empty list")
    model_ids, poses = [], []
    for i, obj in enumerate(objects):
        for key in ("model_id", "pose"):
            if not isinstance(obj, dict) or key not in obj:
                raise fail(f"missing field 'objects[{i}].{key}'")
        if obj["model_id"] not in CATALOGUE:
            raise fail(f"unknown model id '{obj['model_id']}' in 'objects[{i}].model_id' (known: {', '.join(CATALOGUE)})")
        pose = np.asarray(obj["pose"], dtype=np.float64)
        if pose.shape != (7,) or not np.all(np.isfinite(pose)):
            raise fail(f"'objects[{i}].pose' must be 7 finite numbers [x, y, z, qw, qx, qy, qz]")
        if not in_workspace(pose[:2]):
            raise fail(f"'objects[{i}]' at xy {pose[:2].round(3).tolist()} lies outside the workspace")
        model_ids.append(obj["model_id"])
        poses.append(pose)
    target = data["target_index"]
    if not isinstance(target, int) or not 0 <= target < len(model_ids):
        raise fail(f"'target_index' must be an index into 'objects' (0..{len(model_ids) - 1}), got {target!r}")
    if model_ids[target] in NON_TARGET_MODEL_IDS:
        raise fail(f"'target_index' {target} is a {model_ids[target]}, which is never a target")
    goal = data["goal"]
    if not isinstance(goal, dict) or "xy" not in goal or "yaw" not in goal:
        raise fail("missing field 'goal.xy' or 'goal.yaw'")
    poses_arr = np.stack(poses)
    poses_arr[:, 3:] /= np.linalg.norm(poses_arr[:, 3:], axis=1, keepdims=True)
    return SceneSpec(
        model_ids=tuple(model_ids),
        poses=poses_arr,
        target_index=target,
        goal_xy=(float(goal["xy"][0]), float(goal["xy"][1])),
        goal_yaw=float(goal["yaw"]),
        asset_set=data["asset_set"],
        seed=data.get("seed"),
        target_visibility=data.get("target_visibility"),
    )
