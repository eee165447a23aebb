"""The push dataset grouped by state, in a TorchRL replay buffer: each (pile, decision point, target) with
every push tried from it.

One group is one forward pass of the FCN and many labels: the pushes tried from the same saved state
(``aer.pushdata``: 10 per decision point in the training data, 16 in the validation data), relabelled
for one object as the target. :func:`state_groups` builds them from ``PushDataset.examples()`` as a
TensorDict; :func:`group_replay` puts them in a TorchRL replay buffer (memory-mapped storage in the run
folder, a sampler that draws each group once per epoch, its own generator: the buffer's ``state_dict`` is
checkpointed with the run, so a resumed run draws the same batches); :func:`group_inputs` stacks groups'
input maps (the cached heightmaps cropped to each target's ROI); :func:`turn_batch` is the rotation
augmentation (the maps turned by k x 22.5 deg, each action's cell turned with them and its direction
shifted by k) and :func:`mirror_batch` the mirror one (the maps flipped across the row axis, each
direction k mirrored to 16 - k): with quarter turns, the exact symmetries of the grid (D4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage, SamplerWithoutReplacement, TensorDictReplayBuffer

from aer.geometry import NUM_DIRECTIONS, ROI, RoiWindow
from aer.learning.fcn import rotate_maps, turn_actions
from aer.pushdata.dataset import ObservationCache, PushDataset
from aer.pushdata.store import PileRecord

GROUP_KEYS = {
    "pile": "(G,) int64 pile seeds",
    "decision": "(G,) int64 decision points within the pile",
    "target": "(G,) int64 object index taken as the target",
    "own": "(G,) bool: the target is the episode's own target (the one the pile was drawn for)",
    "visibility": "(G,) float32 the target's visibility at the decision point, fraction in [0, 1]",
    "action": "(G, K) int64 flat actions in the target's ROI (aer.geometry.encode_action), -1 padding; K: the most pushes of a group",
    "reward": "(G, K) float32 the env's reward of each push for this target (aer.pushdata.labels)",
    "gain": "(G, K) float32 the target's visibility gain of each push, fraction in [-1, 1] (0 when refused)",
    "executed": "(G, K) bool: the push was executed (the planner found a plan); False for padding",
    "moved": "(G, K) bool: the push moved something in the target's ROI (``aer.pushdata.labels.pile_examples``); False for padding",
}
"""The keys of a state-group TensorDict (batch size G) and what each holds."""


def state_groups(examples: dict[str, np.ndarray]) -> TensorDict:
    """Group ``PushDataset.examples()`` (arrays of length E) by (pile, decision, target), sorted so: a
    TensorDict of batch size G with :data:`GROUP_KEYS`."""
    key = np.stack([examples["pile"], examples["decision"], examples["target"]], 1).astype(np.int64)
    order = np.lexsort(key.T[::-1])
    key = key[order]
    starts = np.flatnonzero(np.r_[True, (key[1:] != key[:-1]).any(1)])
    sizes = np.diff(np.r_[starts, len(order)])
    row, slot = np.repeat(np.arange(len(starts)), sizes), np.arange(len(order)) - np.repeat(starts, sizes)
    gain = np.where(examples["executed"], examples["visibility_after"] - examples["visibility_before"], 0.0)

    def padded(values: np.ndarray, fill, dtype) -> np.ndarray:
        out = np.full((len(starts), int(sizes.max())), fill, dtype)
        out[row, slot] = values[order]
        return out

    columns = {
        "pile": key[starts, 0], "decision": key[starts, 1], "target": key[starts, 2], "own": examples["own"][order][starts].astype(bool),
        "visibility": examples["visibility_before"][order][starts].astype(np.float32), "action": padded(examples["action"], -1, np.int64),
        "reward": padded(examples["reward"], 0.0, np.float32), "gain": padded(gain, 0.0, np.float32),
        "executed": padded(examples["executed"], False, bool), "moved": padded(examples["moved"], False, bool),
    }
    return TensorDict({k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in columns.items()}, batch_size=[len(starts)])


def group_replay(groups: TensorDict, folder: Path, batch_size: int, seed: int) -> TensorDictReplayBuffer:
    """TorchRL's replay buffer holding ``groups`` in a ``LazyMemmapStorage`` under ``folder``, drawing
    ``batch_size`` groups a sample, each group once per epoch, from its own generator seeded with ``seed``
    (its ``state_dict()`` carries the sampler's epoch and the generator: checkpoint it to resume exactly).
    A resumed run writes the same groups over the folder's files (they are remade from the dataset)."""
    buffer = TensorDictReplayBuffer(
        storage=LazyMemmapStorage(len(groups), scratch_dir=folder, existsok=True), sampler=SamplerWithoutReplacement(), batch_size=batch_size,
        generator=torch.Generator().manual_seed(seed),
    )
    buffer.extend(groups)
    return buffer


def group_inputs(dataset: PushDataset, cache: ObservationCache, groups: TensorDict, extra: Sequence[str] = ()) -> torch.Tensor:
    """(B, C, 224, 224) float32 input maps of the B ``groups``, the FCN's inputs in order: the heights,
    metres, and the 0/1 target mask (the env's ``height`` and ``target_mask`` at that decision point with that
    object as the target), then the ``extra`` maps (``PushFCN.input_keys[2:]``): ``object_edges``, the 0/1
    outlines of the objects in the top view (``aer.vision.heightmap.boundaries`` of the cached top-object
    map), and ``target_footprint``, the target's whole 0/1 top-view footprint from its recorded pose
    (:func:`target_footprint`: privileged)."""
    from aer.vision.heightmap import boundaries

    stacks = []
    for seed, d, t in zip(groups["pile"].tolist(), groups["decision"].tolist(), groups["target"].tolist()):
        record = dataset.piles[seed]
        maps = cache.maps(record, seed)
        window = RoiWindow(*(int(v) for v in record.arrays["decision_windows"][d, t]))
        top = window.crop(maps["top"][d])
        stack = [window.crop(maps["height"][d]), top == t]
        for key in extra:
            if key == "object_edges":
                stack.append(boundaries(top))
            elif key == "target_footprint":
                stack.append(window.crop(target_footprint(record, d, t)))
            else:
                raise ValueError(f"no input map {key!r}: aer.learning.fcn.EXTRA_INPUTS names them")
        stacks.append(stack)
    return torch.from_numpy(np.asarray(stacks, np.float32))


def target_footprint(record: PileRecord, decision: int, target: int) -> np.ndarray:
    """(448, 448) bool: object ``target``'s whole top-view footprint at decision point ``decision`` of the
    pile, hidden parts included: its mesh's vertices at its recorded pose (xyz, wxyz), their convex hull on
    the grid (``aer.vision.heightmap.footprint``). Privileged: no observation of the env has it."""
    from aer.vision.heightmap import footprint
    from aer_tasks.objects import model_mesh
    from aer_tasks.poses import pose_matrix

    scene = record.meta["scene"]
    pose = record.arrays["decision_poses"][decision, target].astype(np.float64)
    vertices = np.asarray(model_mesh(scene["objects"][target]["model_id"], scene["asset_set"]).vertices)
    world = vertices @ pose_matrix(pose[:3], pose[3:])[:3, :3].T + pose[:3]
    return footprint(world[:, :2])


def input_tensors(maps: torch.Tensor) -> list[torch.Tensor]:
    """The (B, C, 224, 224) maps of :func:`group_inputs` as the FCN's C (B, 1, 224, 224) arguments."""
    return list(maps.split(1, dim=1))


def turn_batch(maps: torch.Tensor, action: torch.Tensor, k: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Rotation augmentation: (B, C, 224, 224) maps turned by ``k`` (B,) x 22.5 deg about the ROI centre and
    (B, K) actions turned with them (:func:`aer.learning.fcn.turn_actions`: -1 where a cell leaves the ROI)."""
    angles = k.to(torch.float32) * (2 * math.pi / NUM_DIRECTIONS)
    return rotate_maps(maps, angles), turn_actions(action, k)


def mirror_batch(maps: torch.Tensor, action: torch.Tensor, flip: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mirror augmentation: the (B, C, 224, 224) maps of the rows where ``flip`` (B,) bool is set flipped
    across the row axis (column c -> 223 - c, exact on the grid), and their (B, K) actions with them: the
    start cell's column flipped, direction k (angle k x 22.5 deg from +row towards +col) -> (16 - k) % 16."""
    from aer.geometry import decode_action, encode_action

    maps = torch.where(flip[:, None, None, None], maps.flip(-1), maps)
    direction, row, col = (torch.as_tensor(v) for v in decode_action(action.clamp(min=0).numpy()))
    mirrored = torch.as_tensor(encode_action(((NUM_DIRECTIONS - direction) % NUM_DIRECTIONS).numpy(), row.numpy(), (ROI - 1 - col).numpy()))
    return maps, torch.where(flip[:, None] & (action >= 0), mirrored, action)
