"""The push policies on synthetic observations: the non-learned ones, and the candidates a push-centred network chooses among."""

import numpy as np
import torch

from aer import geometry as G
from aer.learning.policies import candidate_pushes, heuristic_push, learned_push, random_push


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


def test_candidates_are_valid_spread_over_the_directions_and_the_same_each_time():
    mask = torch.zeros(16, 224, 224, dtype=torch.bool)
    mask[:, 50:150, 60:160] = True  # 160,000 valid pushes
    mask[7] = False  # a direction with no valid start
    candidates = candidate_pushes(mask.reshape(-1), limit=300)
    assert len(candidates) == 300 and len(set(candidates.tolist())) == 300 and mask.reshape(-1)[candidates].all()
    direction, row, col = G.decode_action(candidates.numpy())
    counts = np.bincount(direction, minlength=16)
    assert counts[7] == 0 and counts[[d for d in range(16) if d != 7]].min() >= 19  # 300 / 15 = 20 each
    assert row.min() < 60 and row.max() > 140 and col.min() < 70 and col.max() > 150  # spread over the valid cells
    assert torch.equal(candidate_pushes(mask.reshape(-1), limit=300), candidates)
    few = torch.zeros(16 * 224 * 224, dtype=torch.bool)
    few[[3, 99]] = True
    assert candidate_pushes(few, limit=300).tolist() == [3, 99]


def test_a_push_centred_network_picks_its_best_candidate():
    from aer.learning.fcn import FCNConfig, PushFCN

    torch.manual_seed(0)
    net = PushFCN(FCNConfig(directions="crops", width=8, groups=4)).eval()
    height, target, mask = observation()
    chosen = learned_push(net, height, target, mask)
    candidates = candidate_pushes(mask)
    with torch.no_grad():
        q = net.q_at(height[None], target[None], candidates[None])[0]
    assert chosen in candidates.tolist() and q[candidates.tolist().index(chosen)] == q.max()


def test_any_network_that_maps_every_push_is_followed_greedily():
    """A network that is not the project's FCN (the benchmark's VPG-style baseline is one) gets the masked argmax."""

    class LastCellNet(torch.nn.Module):
        def forward(self, height, target_mask):
            return torch.arange(16 * 224 * 224, dtype=torch.float32)  # the last flat push scores highest

    height, target, mask = observation()
    mask[-1000:] = False
    assert learned_push(LastCellNet(), height, target, mask) == 16 * 224 * 224 - 1001
