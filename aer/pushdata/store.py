"""How the push dataset is stored: one compressed ``.npz`` per pile, states and outcomes, no images.

A pile's file holds its scene file (models, settled poses, target, goal), its decision points (the whole
simulation state as a flat float32 vector, every object's pose, visible and alone pixels, and ROI
origin) and every push tried from them (the push in world terms, its status, every object's view and
heightmap change after it, the state right after it, the grasp tried after the continuation push). An
observation is regenerated from a stored state (``aer.pushdata.observations``), never stored.

Array names and shapes (D decision points, P pushes, N objects, S state floats):

- ``decision_state`` (D, S) float32, ``decision_poses`` (D, N, 7) float32, ``decision_visible`` and
  ``decision_alone`` (D, N) int32, ``decision_windows`` (D, N, 2) int16 ROI origin (row, col) of each
  object in the 448 x 448 grid (-1 when out of sight), ``decision_seed`` (D,) int64 planner seeds;
- ``push_decision`` (P,) int32 index of the decision point, ``push_action`` (P,) int64 flat action in the
  episode target's ROI, ``push_direction`` (P,) int8, ``push_start_xy`` (P, 2) float64 world metres,
  ``push_status`` (P,) str, ``push_sim_time_s`` (P,) float32, ``push_wall_s`` (P,) float32 (restore,
  push, look and labels; the grasp excluded), ``push_timing_s`` (P, 4) float32 seconds of its restore,
  planning, whole primitive (planning included) and look,
  ``push_visible`` / ``push_alone`` / ``push_changed_cells`` (P, N) int32, ``push_state`` (P, S) float32
  (right after the push), ``push_grasp`` (P,) str ('' when no grasp was tried, else its status),
  ``push_fault`` (P,) str;
- ``meta``: a JSON string with the scene file, the state layout, the seed, the commit, and the pile's wall
  time (``wall_s``) and its start and end (``started``, ``finished``: Unix time).
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

FORMAT_VERSION = 1


@dataclass(frozen=True)
class PileRecord:
    """One pile's decision points and pushes (the arrays of the module docstring) and its ``meta``."""

    arrays: dict[str, np.ndarray]
    meta: dict

    @property
    def num_pushes(self) -> int:
        return len(self.arrays["push_action"])

    @property
    def num_decisions(self) -> int:
        return len(self.arrays["decision_seed"])

    @property
    def executed(self) -> np.ndarray:
        """(P,) bool: the push segment ran (statuses other than 'no_plan_approach/descend/push')."""
        return ~np.isin(self.arrays["push_status"], ["no_plan_approach", "no_plan_descend", "no_plan_push"])

    def state_dict(self, flat: np.ndarray) -> dict:
        """A flat state vector of this pile (a row of ``decision_state`` or ``push_state``) as a state dict
        for ``task.set_state_dict``."""
        return unflatten_state(flat, self.meta["state_layout"])


def flatten_state(state: dict) -> tuple[np.ndarray, list]:
    """A ManiSkill state dict (nested dicts of (1, k) tensors) -> (S,) float32 and its layout
    ``[[path, k], ...]`` (paths like ``actors/obj_00``)."""
    parts, layout = [], []

    def walk(node: dict, prefix: str):
        for key, value in node.items():
            if isinstance(value, dict):
                walk(value, f"{prefix}{key}/")
            else:
                array = value.numpy().reshape(-1).astype(np.float32)
                parts.append(array)
                layout.append([f"{prefix}{key}", int(array.size)])

    walk(state, "")
    return np.concatenate(parts), layout


def unflatten_state(flat: np.ndarray, layout: list) -> dict:
    """Inverse of :func:`flatten_state` (exact: float32 in, float32 out)."""
    state: dict = {}
    offset = 0
    for path, size in layout:
        *parents, leaf = path.split("/")
        node = state
        for parent in parents:
            node = node.setdefault(parent, {})
        node[leaf] = torch.from_numpy(np.array(flat[offset : offset + size], np.float32)).reshape(1, size)
        offset += size
    return state


def pile_checksums(folder: Path) -> dict[str, str]:
    """``{"piles/<seed>.npz": sha256 hex}`` for every pile record under ``folder`` (the dataset's manifest
    carries it, so a copy of the dataset can be checked file by file)."""
    return {f"piles/{p.name}": hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted((Path(folder) / "piles").glob("*.npz"))}


def pile_path(folder: Path, seed: int) -> Path:
    """Where pile ``seed``'s record lives in a dataset folder."""
    return Path(folder) / "piles" / f"{seed}.npz"


def save_pile(record: PileRecord, path: Path) -> None:
    """Write ``record`` atomically (a killed run never leaves a torn file behind)."""
    write_pile_bytes(pile_bytes(record), path)


def pile_bytes(record: PileRecord) -> bytes:
    """``record`` as the bytes of its ``.npz`` file (what a collector job sends its driver)."""
    import io

    buffer = io.BytesIO()
    np.savez_compressed(buffer, meta=np.array(json.dumps({**record.meta, "format": FORMAT_VERSION})), **record.arrays)
    return buffer.getvalue()


def write_pile_bytes(data: bytes, path: Path) -> None:
    """Write a pile file's bytes (:func:`pile_bytes`) to ``path`` through a renamed temporary file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def load_pile(path: Path) -> PileRecord:
    """Read a pile record; a clear error names the file when it is not one."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files if k != "meta"}
            meta = json.loads(str(data["meta"]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as error:
        raise ValueError(f"{path} is not a push-dataset pile record ({error}): delete it and collect that pile again") from error
    if meta.get("format") != FORMAT_VERSION:
        raise ValueError(f"{path} has format {meta.get('format')}, this code reads {FORMAT_VERSION}: collect it again")
    return PileRecord(arrays, meta)
