"""Push policies that need no learning, over the TorchRL env's TensorDict keys (never simulator state).

- :func:`random_push`: uniform among the valid pushes (the paper's 'random' baseline);
- :func:`heuristic_push`: push the tallest object next to the target away from it;
- :func:`learned_push`: the trained network's best valid push (greedy): over every valid push from an FCN's
  Q map, or over :func:`candidate_pushes` for a push-centred network (``directions='crops'``), which scores
  given pushes only.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from aer import geometry
from aer.geometry import CELL_M, NUM_DIRECTIONS, ROI

NEIGHBOURHOOD_M = 0.04
"""Occluders are looked for within this distance of the target's visible cells, metres."""
CANDIDATE_PUSHES = 256
"""Valid pushes a push-centred network scores per decision (:func:`candidate_pushes`)."""


def random_push(action_mask: torch.Tensor, rng: np.random.Generator) -> int:
    """A uniformly drawn valid action index; ``action_mask``: (16 * 224 * 224,) bool with at least one True."""
    valid = np.flatnonzero(action_mask.numpy())
    if valid.size == 0:
        raise ValueError("no valid push: the episode should have ended")
    return int(valid[rng.integers(valid.size)])


def heuristic_push(height: torch.Tensor, target_mask: torch.Tensor, action_mask: torch.Tensor, rng: np.random.Generator) -> int:
    """Push the tallest neighbour of the target away from it.

    ``height``: (1, 224, 224) metres; ``target_mask``: (1, 224, 224) 0/1; ``action_mask``: (16 * 224 * 224,).
    The direction points from the target's centroid to that neighbour's; the start is the valid start for
    that direction nearest the target, so the cup sweeps from the target's side through the neighbour.
    With no neighbour taller than the table, or no valid start in that direction, a random valid push.
    """
    heights, target = height[0].numpy(), target_mask[0].numpy() > 0.5
    mask = action_mask.numpy().reshape(NUM_DIRECTIONS, ROI, ROI)
    occluder = _tallest_neighbour(heights, target)
    if occluder is None or not target.any():
        return random_push(action_mask, rng)
    target_centre = np.argwhere(target).mean(0)
    away = occluder - target_centre
    direction = geometry.angle_to_direction(float(np.arctan2(away[1], away[0])))
    for k in (direction, (direction + 1) % NUM_DIRECTIONS, (direction - 1) % NUM_DIRECTIONS):
        starts = np.argwhere(mask[k])
        if len(starts):
            row, col = starts[np.argmin(np.linalg.norm(starts - target_centre, axis=1))]
            return int(geometry.encode_action(k, row, col))
    return random_push(action_mask, rng)


def _tallest_neighbour(heights: np.ndarray, target: np.ndarray) -> np.ndarray | None:
    """(2,) ROI centroid of the tallest non-target cells (within 2 cm of the top height) lying within
    ``NEIGHBOURHOOD_M`` of the target, or None when nothing there stands above 1 cm."""
    radius = int(np.ceil(NEIGHBOURHOOD_M / CELL_M))
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    near = (cv2.dilate(target.astype(np.uint8), disk) > 0) & ~target
    candidates = np.where(near, heights, 0.0)
    top = candidates.max()
    if top <= 0.01:
        return None
    return np.argwhere(candidates >= top - 0.02).mean(0)


def learned_push(net: torch.nn.Module, height: torch.Tensor, target_mask: torch.Tensor, action_mask: torch.Tensor) -> int:
    """The valid action with the highest Q value of ``net`` (an ``aer.learning.fcn.PushFCN``); inputs as
    above. A push-centred network ('crops') chooses among :func:`candidate_pushes`."""
    from aer.learning.fcn import PushFCN

    with torch.no_grad():
        if isinstance(net, PushFCN) and net.config.directions == "crops":  # (a baseline network has no config)
            candidates = candidate_pushes(action_mask)
            q = net.q_at(height[None], target_mask[None], candidates[None])[0]
            return int(candidates[q.argmax()])
        q = net(height, target_mask).reshape(-1)
    return int(torch.where(action_mask.reshape(-1), q, -torch.inf).argmax())


def candidate_pushes(action_mask: torch.Tensor, limit: int = CANDIDATE_PUSHES) -> torch.Tensor:
    """(N,) int64 flat valid actions, N = min(limit, valid pushes): evenly spaced along the flat valid indices
    of the (16 * 224 * 224,) bool ``action_mask`` (direction-major), so each direction gets its share and,
    within one, its starts spread over the valid cells. Deterministic: the same mask gives the same candidates."""
    valid = torch.nonzero(action_mask.reshape(-1))[:, 0]
    if len(valid) == 0:
        raise ValueError("no valid push: the episode should have ended")
    if len(valid) <= limit:
        return valid
    return valid[torch.linspace(0, len(valid) - 1, limit).round().long()]
