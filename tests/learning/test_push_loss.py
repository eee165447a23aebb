"""The push FCN's loss: TorchRL's DQNLoss on a state group's pushes (each a terminal transition, its
reward its target) and the ranking term beside it, on the real FCN in its three modes; online, the same loss
bootstraps from the target network as TorchRL's DQN over a QValueActor does."""

import pytest
import torch

from aer.geometry import ROI, encode_action
from aer.learning.fcn import FCNConfig, PushFCN
from aer.learning.push_loss import GroupLoss, group_transitions, ranking_loss

PUSHES = torch.tensor([[encode_action(0, 100, 90), encode_action(3, 120, 130), -1],
                       [encode_action(15, 112, 112), encode_action(4, 60, 150), encode_action(3, 100, 100)]])
REWARD = torch.tensor([[0.5, 0.0, 0.0], [1.0, -0.2, 0.3]])


@pytest.mark.parametrize("directions", ["channels", "rotate", "equivariant"])
def test_the_dqn_part_is_huber_to_each_pushs_reward_and_trains_the_network(directions):
    torch.manual_seed(0)
    net = PushFCN(FCNConfig(directions=directions))
    height, mask = torch.rand(2, 1, ROI, ROI) * 0.1, (torch.rand(2, 1, ROI, ROI) > 0.9).float()
    transitions = group_transitions(torch.cat([height, mask], 1), PUSHES, REWARD, net.input_keys)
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


def test_the_best_margin_hinge_is_zero_once_the_best_push_leads_each_other_by_its_gain_gap():
    gain = torch.tensor([[0.3, 0.1, 0.29, 0.9]])
    ranked = torch.tensor([[True, True, True, False]])  # the refused push's gain is not the best
    lead, pairs = ranking_loss(torch.tensor([[0.5, 0.2, 0.0, 9.0]]), gain, ranked, "best_margin")
    assert pairs == 1 and lead.item() == 0.0  # (0, 1) only: push 2 is 0.01 behind the best, under the 0.02 margin
    short, _ = ranking_loss(torch.tensor([[0.25, 0.2, 0.0, 9.0]]), gain, ranked, "best_margin")
    assert short.item() == pytest.approx(0.2 - 0.05)  # a lead of 0.05 over push 1 where its gain gap is 0.2
    assert ranking_loss(torch.zeros(1, 4), gain, torch.tensor([[True, False, False, False]]), "best_margin")[1] == 0


def test_pushes_that_moved_nothing_weigh_still_weight_in_the_huber_term():
    torch.manual_seed(0)
    net = PushFCN(FCNConfig())
    height, mask = torch.rand(2, 1, ROI, ROI) * 0.1, (torch.rand(2, 1, ROI, ROI) > 0.9).float()
    transitions = group_transitions(torch.cat([height, mask], 1), PUSHES, REWARD, net.input_keys)
    moved = torch.tensor([[True, False, False], [False, True, True]])
    with torch.no_grad():
        q = net.q_at(height, mask, PUSHES)
    huber = torch.nn.functional.smooth_l1_loss(q, REWARD, reduction="none")
    fitted, weight = PUSHES >= 0, torch.where(moved, 1.0, 0.1)
    losses = GroupLoss(net, rank_weight=0.0, still_weight=0.1)(transitions, REWARD, fitted, moved)
    assert losses["loss_td"].item() == pytest.approx(((weight * huber)[fitted].sum() / weight[fitted].sum()).item(), rel=1e-5)
    unweighted = GroupLoss(net, rank_weight=0.0)(transitions, REWARD, fitted, moved)  # still_weight 1: the plain mean
    assert unweighted["loss_td"].item() == pytest.approx(huber[fitted].mean().item(), rel=1e-5)


def test_online_transitions_at_gamma_0_fit_each_push_to_its_reward():
    """Online DQN at gamma 0 (issue 37's fine-tune candidate): no target network, and each sampled push's
    TD loss is the Huber distance from its Q to its reward, whatever the next state holds."""
    from tensordict import TensorDict

    from aer.geometry import NUM_DIRECTIONS
    from aer.learning.push_loss import online_transitions

    torch.manual_seed(0)
    n, b = NUM_DIRECTIONS * ROI * ROI, 3
    net = PushFCN(FCNConfig(width=8, groups=4))
    obs = lambda: {"height": torch.rand(b, 1, ROI, ROI) * 0.1, "target_mask": (torch.rand(b, 1, ROI, ROI) > 0.9).float(),  # noqa: E731
                   "action_mask": torch.rand(b, n) > 0.5}
    reward = torch.tensor([[0.5], [-0.1], [1.0]])
    batch = TensorDict({**obs(), "action": torch.randint(n, (b,)), "next": {**obs(), "reward": reward,
                        "done": torch.zeros(b, 1, dtype=torch.bool), "terminated": torch.zeros(b, 1, dtype=torch.bool)}}, [b])
    ours = GroupLoss(net, gamma=0.0, rank_weight=0.0)
    assert not ours.dqn.delay_value  # no target network, so the trainer builds no target updater
    with torch.no_grad():
        q = net(batch["height"], batch["target_mask"]).reshape(b, n).gather(1, batch["action"][:, None])
    expected = torch.nn.functional.smooth_l1_loss(q, reward, reduction="mean").item()
    assert ours(online_transitions(batch))["loss_td"].item() == pytest.approx(expected, rel=1e-5)


def test_online_transitions_bootstrap_from_the_target_networks_best_allowed_push_as_torchrls_qvalue_dqn_does():
    """One push per state, gamma 0.5: the loss equals TorchRL's DQNLoss over a QValueActor on the full Q map
    (what the trainer used before), and the target network moves only when HardUpdate copies it."""
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule
    from torchrl.data import Categorical
    from torchrl.modules import QValueActor
    from torchrl.objectives import DQNLoss, HardUpdate

    from aer.geometry import NUM_DIRECTIONS
    from aer.learning.push_loss import online_transitions

    torch.manual_seed(0)
    n, b = NUM_DIRECTIONS * ROI * ROI, 3
    net = PushFCN(FCNConfig())
    obs = lambda: {"height": torch.rand(b, 1, ROI, ROI) * 0.1, "target_mask": (torch.rand(b, 1, ROI, ROI) > 0.9).float(),  # noqa: E731
                   "action_mask": torch.rand(b, n) > 0.5}
    batch = TensorDict({**obs(), "action": torch.randint(n, (b,)), "next": {**obs(), "reward": torch.tensor([[0.5], [-0.1], [1.0]]),
                        "done": torch.tensor([[False], [False], [True]]), "terminated": torch.tensor([[False], [False], [True]])}}, [b])
    ours = GroupLoss(net, gamma=0.5, rank_weight=0.0)
    spec = Categorical(n=n, shape=(), dtype=torch.int64)
    actor = QValueActor(TensorDictModule(net, in_keys=["height", "target_mask"], out_keys=["action_value"]), in_keys=["height", "target_mask"],
                        spec=spec, action_mask_key="action_mask")
    theirs = DQNLoss(actor, loss_function="smooth_l1", delay_value=True, action_space=spec)
    theirs.make_value_estimator(gamma=0.5)
    first = ours(online_transitions(batch))["loss_td"].item()
    assert first == pytest.approx(theirs(batch.clone())["loss"].item(), rel=1e-5)
    updater = HardUpdate(ours.dqn, value_network_update_interval=2)
    with torch.no_grad():
        net.net.head.bias += 1.0  # the online network moves; the target network has not yet
    moved = ours(online_transitions(batch))["loss_td"].item()
    assert moved != pytest.approx(first)
    updater.step()
    assert ours(online_transitions(batch))["loss_td"].item() == pytest.approx(moved)  # one step of 2: no copy yet
    updater.step()
    copied = ours(online_transitions(batch))["loss_td"].item()
    assert copied != pytest.approx(moved)
