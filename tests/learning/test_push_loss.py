"""The pre-training loss: TorchRL's DQNLoss on a state group's pushes (each a terminal transition, its
reward its target) and the ranking term beside it, on the real FCN in both modes."""

import pytest
import torch

from aer.geometry import ROI, encode_action
from aer.learning.fcn import FCNConfig, PushFCN
from aer.learning.push_loss import GroupLoss, group_transitions, ranking_loss

PUSHES = torch.tensor([[encode_action(0, 100, 90), encode_action(3, 120, 130), -1],
                       [encode_action(15, 112, 112), encode_action(4, 60, 150), encode_action(3, 100, 100)]])
REWARD = torch.tensor([[0.5, 0.0, 0.0], [1.0, -0.2, 0.3]])


@pytest.mark.parametrize("directions", ["channels", "rotate"])
def test_the_dqn_part_is_huber_to_each_pushs_reward_and_trains_the_network(directions):
    torch.manual_seed(0)
    net = PushFCN(FCNConfig(directions=directions))
    height, mask = torch.rand(2, 1, ROI, ROI) * 0.1, (torch.rand(2, 1, ROI, ROI) > 0.9).float()
    transitions = group_transitions(height, mask, PUSHES, REWARD)
    losses = GroupLoss(net, rank_weight=0.0)(transitions, REWARD, PUSHES >= 0)
    with torch.no_grad():
        q = net.q_at(height, mask, PUSHES)
    fitted = PUSHES >= 0
    assert losses["loss_td"].item() == pytest.approx(torch.nn.functional.smooth_l1_loss(q[fitted], REWARD[fitted]).item(), rel=1e-5)
    assert torch.allclose(transitions["td_error"][..., 0][fitted], (q - REWARD)[fitted] ** 2, atol=1e-6)  # DQNLoss's priority
    losses["loss"].backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in net.net.head.parameters())


def test_the_pairwise_ranking_counts_the_pairs_and_prefers_the_gains_order():
    gain, ranked = torch.tensor([[0.3, 0.1, 0.1, -0.05]]), torch.ones(1, 4, dtype=torch.bool)
    right, pairs = ranking_loss(torch.tensor([[0.6, 0.3, 0.3, 0.0]]), gain, ranked)
    wrong, _ = ranking_loss(torch.tensor([[0.0, 0.3, 0.3, 0.6]]), gain, ranked)
    assert pairs == 5  # (0,1) (0,2) (0,3) (1,3) (2,3); the tie 1-2 is not ranked
    assert right < 0.1 < 2.0 < wrong
    ranked[0, 0] = False  # a refused push is never ranked
    assert ranking_loss(torch.zeros(1, 4), gain, ranked)[1] == 2


def test_the_listwise_ranking_is_smallest_when_q_orders_the_pushes_as_their_gains_and_skips_hidden_ones():
    gain = torch.tensor([[0.3, 0.1, -0.05, 0.9]])
    ranked = torch.tensor([[True, True, True, False]])  # the last push was refused: its gain must not count
    right, lists = ranking_loss(torch.tensor([[0.6, 0.3, 0.0, -5.0]]), gain, ranked, "listwise")
    wrong, _ = ranking_loss(torch.tensor([[0.0, 0.3, 0.6, 5.0]]), gain, ranked, "listwise")
    hidden_moved, _ = ranking_loss(torch.tensor([[0.6, 0.3, 0.0, 5.0]]), gain, ranked, "listwise")
    assert lists == 1 and right < 0.2 < 4.0 < wrong
    assert hidden_moved.item() == pytest.approx(right.item())
    assert ranking_loss(torch.zeros(1, 4), gain, torch.tensor([[True, False, False, False]]), "listwise")[1] == 0  # one push: no list
