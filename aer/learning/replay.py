"""The replay buffer's stored form of a transition and the storage checkpointer that leaves it in place.

A transition is about 2.4 MB as the env returns it (float32 heights and masks, a bool action mask over
16 x 224 x 224 pushes, for the observation and the next one). :func:`compact` stores it in about 0.5 MB:
heights float16, target masks bool, action masks packed to bits, no Q maps; :func:`expand` undoes it
before each update. The buffer itself is TorchRL's ``TensorDictPrioritizedReplayBuffer`` over a
``LazyMemmapStorage`` in the run folder (``buffer_storage/``), built in :func:`aer.learning.trainer.build`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from aer.geometry import NUM_DIRECTIONS, ROI


def compact(batch: TensorDict) -> TensorDict:
    """Transitions as stored: heights float16, target masks bool, action masks packed to bits; no Q maps.

    ``batch``: (B,) transitions as the env writes them (``height`` (B, 1, 224, 224) float32 metres,
    ``target_mask`` (B, 1, 224, 224) 0/1, ``action_mask`` (B, 16 * 224 * 224) bool, and the same under
    ``next``); the stored ``action_mask`` is (B, 16 * 224 * 224 / 8) uint8."""
    out = TensorDict({"action": batch["action"]}, batch.shape)
    for prefix in ((), ("next",)):
        src = batch[prefix] if prefix else batch
        out[prefix + ("height",)] = src["height"].to(torch.float16)
        out[prefix + ("target_mask",)] = src["target_mask"] > 0.5
        out[prefix + ("action_mask",)] = torch.from_numpy(np.packbits(src["action_mask"].numpy(), axis=-1))
        out[prefix + ("visibility",)] = src["visibility"]
    for key in ("reward", "done", "terminated", "truncated"):
        out["next", key] = batch["next", key]
    return out


def expand(stored: TensorDict) -> TensorDict:
    """Inverse of :func:`compact` (float32 heights and masks, bool action masks)."""
    out = stored.clone()
    n = NUM_DIRECTIONS * ROI * ROI
    for prefix in ((), ("next",)):
        out[prefix + ("height",)] = stored[prefix + ("height",)].to(torch.float32)
        out[prefix + ("target_mask",)] = stored[prefix + ("target_mask",)].to(torch.float32)
        bits = np.unpackbits(stored[prefix + ("action_mask",)].numpy(), axis=-1, count=n)
        out[prefix + ("action_mask",)] = torch.from_numpy(bits.astype(bool))
    return out


def in_place_checkpointer(max_writes_between: int):
    """A TorchRL storage checkpointer for the run folder's ``LazyMemmapStorage`` that leaves the stored
    transitions in the storage's own memmap files (``buffer_storage/``) and writes only their count,
    instead of copying the whole storage at each checkpoint (5000 slots: 2.4 GB, about 20 s, a sixth of
    training's wall time).

    The writer fills slots in order, so the slots a checkpoint holds stay untouched until the next one as
    long as ``len + max_writes_between <= max_size`` (``max_writes_between``: the most transitions between
    two checkpoints). When that does not hold, the checkpoint copies the storage as TorchRL's does, and
    :meth:`loads` reads either kind. The memmap files are shared mappings, so a killed process loses
    nothing written to them.
    """
    from torchrl.data.replay_buffers.checkpointers import TensorStorageCheckpointer

    class InPlaceCheckpointer(TensorStorageCheckpointer):
        def dumps(self, storage, path):
            if not storage.initialized or len(storage) + max_writes_between > storage.max_size:
                return super().dumps(storage, path)
            Path(path).mkdir(exist_ok=True)
            self._write_metadata(Path(path), {"in_place": True}, is_pytree=False, length=len(storage))

        def loads(self, storage, path):
            length, in_place = stored_length(Path(path))
            if not in_place:
                return super().loads(storage, path)
            storage._storage = TensorDict.load_memmap(storage.scratch_dir)
            storage.initialized = True
            storage._len = length

    return InPlaceCheckpointer()


def stored_length(storage_checkpoint: Path) -> tuple[int, bool]:
    """(transitions stored, whether they stayed in place in ``buffer_storage/``) of a buffer checkpoint's
    ``storage/`` folder, from its metadata (:func:`in_place_checkpointer`)."""
    metadata = json.loads((storage_checkpoint / "storage_metadata.json").read_text())
    return metadata["len"], bool(metadata["metadata"].get("in_place"))
