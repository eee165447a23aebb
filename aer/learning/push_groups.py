"""The push dataset grouped by state: each (pile, decision point, target) with every push tried from it.

One group is one forward pass of the FCN and many labels: the pushes tried from the same saved state
(``aer.pushdata``: 10 per decision point in the training data, 16 in the validation data), relabelled
for one object as the target. :func:`state_groups` builds them from ``PushDataset.examples()``;
:func:`group_inputs` stacks groups' inputs (the cached heightmaps cropped to each target's ROI);
:func:`turn_batch` is the rotation augmentation (the maps turned by k x 22.5 deg, each action's cell
turned with them and its direction shifted by k).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import torch

from aer.geometry import NUM_DIRECTIONS, RoiWindow
from aer.learning.fcn import rotate_maps, turn_actions
from aer.pushdata.dataset import ObservationCache, PushDataset


@dataclass(frozen=True)
class StateGroups:
    """G groups, K = the most pushes in one group; padded entries have ``action`` -1."""

    pile: np.ndarray
    """(G,) int64 pile seeds."""
    decision: np.ndarray
    """(G,) int32 decision points within the pile."""
    target: np.ndarray
    """(G,) int16 object index taken as the target."""
    own: np.ndarray
    """(G,) bool: the target is the episode's own target (the one the pile was drawn for)."""
    visibility: np.ndarray
    """(G,) float32 the target's visibility at the decision point, fraction in [0, 1]."""
    action: np.ndarray
    """(G, K) int64 flat actions in the target's ROI (``aer.geometry.encode_action``), -1 padding."""
    reward: np.ndarray
    """(G, K) float32 the env's reward of each push for this target (``aer.pushdata.labels``)."""
    gain: np.ndarray
    """(G, K) float32 the target's visibility gain of each push, fraction in [-1, 1] (0 when refused)."""
    executed: np.ndarray
    """(G, K) bool: the push was executed (the planner found a plan); False for padding."""

    def __len__(self) -> int:
        return len(self.pile)

    def subset(self, index: np.ndarray) -> StateGroups:
        """The groups ``index`` (an index array or a boolean mask over the G groups)."""
        return StateGroups(*(getattr(self, f.name)[index] for f in fields(self)))


def state_groups(examples: dict[str, np.ndarray]) -> StateGroups:
    """Group ``PushDataset.examples()`` (arrays of length E) by (pile, decision, target), sorted so."""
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

    return StateGroups(
        pile=key[starts, 0], decision=key[starts, 1].astype(np.int32), target=key[starts, 2].astype(np.int16),
        own=examples["own"][order][starts], visibility=examples["visibility_before"][order][starts].astype(np.float32), action=padded(examples["action"], -1, np.int64),
        reward=padded(examples["reward"], 0.0, np.float32), gain=padded(gain, 0.0, np.float32),
        executed=padded(examples["executed"], False, bool),
    )


def group_inputs(dataset: PushDataset, cache: ObservationCache, groups: StateGroups, index: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, 1, 224, 224) float32 heights, metres, and (B, 1, 224, 224) 0/1 target masks of groups ``index``
    (the env's ``height`` and ``target_mask`` at that decision point with that object as the target)."""
    heights, masks = [], []
    for i in np.asarray(index).reshape(-1):
        seed, d, t = int(groups.pile[i]), int(groups.decision[i]), int(groups.target[i])
        record = dataset.piles[seed]
        maps = cache.maps(record, seed)
        window = RoiWindow(*(int(v) for v in record.arrays["decision_windows"][d, t]))
        heights.append(window.crop(maps["height"][d]))
        masks.append(window.crop(maps["top"][d]) == t)
    height = torch.from_numpy(np.stack(heights).astype(np.float32))[:, None]
    return height, torch.from_numpy(np.stack(masks).astype(np.float32))[:, None]


def turn_batch(height: torch.Tensor, mask: torch.Tensor, action: torch.Tensor, k: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Rotation augmentation: (B, 1, 224, 224) maps turned by ``k`` (B,) x 22.5 deg about the ROI centre and
    (B, K) actions turned with them (:func:`aer.learning.fcn.turn_actions`: -1 where a cell leaves the ROI)."""
    angles = k.to(torch.float32) * (2 * math.pi / NUM_DIRECTIONS)
    return rotate_maps(height, angles), rotate_maps(mask, angles), turn_actions(action, k)
