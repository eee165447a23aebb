"""The non-learned push policies on synthetic observations."""

import numpy as np
import torch

from aer import geometry as G
from aer.learning.policies import heuristic_push, random_push


def observation():
    """Target block at the ROI centre with a tall neighbour on its +col side; every push valid."""
    height = torch.zeros(1, 224, 224)
    target = torch.zeros(1, 224, 224)
    target[0, 100:124, 100:124] = 1
    height[0, 100:124, 100:124] = 0.05
    height[0, 100:124, 128:150] = 0.20  # the occluder, beside the target along +col (world +y)
    return height, target, torch.ones(16 * 224 * 224, dtype=torch.bool)


def test_random_push_draws_only_valid_actions():
    mask = torch.zeros(16 * 224 * 224, dtype=torch.bool)
    valid = torch.tensor([5, 70_000, 802_815])
    mask[valid] = True
    rng = np.random.default_rng(0)
    drawn = {random_push(mask, rng) for _ in range(50)}
    assert drawn == set(valid.tolist())


def test_heuristic_pushes_the_tall_neighbour_away_from_the_target():
    height, target, mask = observation()
    k, row, col = G.decode_action(heuristic_push(height, target, mask, np.random.default_rng(0)))
    assert k == G.angle_to_direction(np.pi / 2)  # towards +col, away from the target
    assert 100 <= row < 124 and 100 <= col < 124  # starts on the target's side


def test_heuristic_falls_back_to_a_valid_push_without_a_neighbour():
    height, target, mask = observation()
    height[0, :, 128:] = 0.0
    mask[:] = False
    mask[12345] = True
    assert heuristic_push(height, target, mask, np.random.default_rng(0)) == 12345
