"""The push FCN's loss, one for pre-training and online DQN: TorchRL's ``DQNLoss`` on the pushes out of
a state, and a ranking term beside it.

A batch holds B states and K pushes out of each: a state group of the push dataset
(:mod:`aer.learning.push_groups`, K up to 16) or, online, one collected transition (K = 1). ``DQNLoss``
fits each push's Q to its TD(0) target ``reward + gamma (1 - terminated) max_a' Q_target(next, a')``
under its Huber loss.

- Pre-training (gamma 0): a branch label (``aer.pushdata``) is a terminal transition, one push executed
  from a saved state with the env's reward for it and nothing after it (each push is followed by a fresh
  look and a new choice: ``results/learned/README.md``), so its target is its reward. The value estimator
  runs no network: it reads the next state's value, 0, from the batch (:func:`group_transitions`).
- Online (gamma > 0, :mod:`aer.learning.trainer`): the estimator runs :func:`next_value_network` (the
  masked max of the target network's Q over the next state's pushes) with DQNLoss's target parameters,
  which TorchRL's ``HardUpdate`` refreshes (:func:`online_transitions` lays transitions out).

- :func:`group_q_network` is the value network DQNLoss runs: ``PushFCN.q_at``, the Q of each of the
  state's K pushes as a (B, K, 1) ``action_value`` (each push a transition whose one action is that push,
  so DQNLoss's ``action`` is 0). In rotate mode only the directions pushed are computed.
- :class:`GroupLoss` is DQNLoss so configured (unreduced, so padding and pushes turned out of the ROI are
  left out of the mean) plus ``rank_weight`` x :func:`ranking_loss` over a group's executed pushes: the
  paper's reward is a step function of the visibility gain, and the ranking keeps the gains' order
  inside a step.
"""

from __future__ import annotations

from typing import Literal

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torch.nn import functional as F

from aer.learning.fcn import PushFCN
from aer.learning.push_groups import input_tensors

RankLoss = Literal["pairwise", "listwise", "best_margin"]


class _GroupQ(nn.Module):
    """(B, K) flat pushes (-1: none) and the (B, 1, 224, 224) input maps (heights, target masks, ...) ->
    (B, K, 1) the pushes' Q (0 at -1)."""

    def __init__(self, net: PushFCN):
        super().__init__()
        self.net = net

    def forward(self, push: torch.Tensor, height: torch.Tensor, target_mask: torch.Tensor, *more: torch.Tensor) -> torch.Tensor:
        return self.net.q_at(height, target_mask, push, *more)[..., None]


class _NextMaxQ(nn.Module):
    """(B, 1, 224, 224) next heights and target masks and (B, 16 * 224 * 224) action masks -> (B, 1, 1) the
    largest Q of an allowed push (0 where none is allowed)."""

    def __init__(self, net: PushFCN):
        super().__init__()
        self.net = net

    def forward(self, height: torch.Tensor, target_mask: torch.Tensor, action_mask: torch.Tensor) -> torch.Tensor:
        q = torch.where(action_mask, self.net(height, target_mask), torch.finfo(height.dtype).min).amax(1)
        return torch.where(action_mask.any(1), q, 0.0)[:, None, None]


def next_value_network(net: PushFCN) -> TensorDictModule:
    """The value estimator's network online: reads the next state's ``height``, ``target_mask`` and
    ``action_mask``, writes ``state_value`` (B, 1, 1). Its parameters are laid out as
    :func:`group_q_network`'s, so DQNLoss's target parameters load into it."""
    return TensorDictModule(_NextMaxQ(net), in_keys=["height", "target_mask", "action_mask"], out_keys=["state_value"])


def group_q_network(net: PushFCN) -> TensorDictModule:
    """The value network of :class:`GroupLoss`: reads ``push`` (B, K) and ``net.input_keys`` (``height``,
    ``target_mask``, ...), writes ``action_value`` (B, K, 1), the Q of each push (sharing ``net``'s parameters)."""
    return TensorDictModule(_GroupQ(net), in_keys=["push", *net.input_keys], out_keys=["action_value"])


def group_transitions(maps: torch.Tensor, push: torch.Tensor, reward: torch.Tensor, keys: list[str]) -> TensorDict:
    """B groups as K terminal transitions each: the (B, C, 224, 224) input ``maps`` under their C ``keys``
    (``PushFCN.input_keys``: ``height``, ``target_mask``, ...; each (B, 1, 224, 224)), ``push`` (B, K) flat
    actions (-1: not fitted), ``action`` (B, K) zeros (each push is its transition's one action) and under
    ``next``: ``reward`` (B, K, 1), ``done`` and ``terminated`` (B, K, 1) True, ``state_value`` (B, K, 1) 0."""
    b, k = push.shape
    ones = torch.ones(b, k, 1, dtype=torch.bool)
    return TensorDict({
        **dict(zip(keys, input_tensors(maps), strict=True)), "push": push, "action": torch.zeros(b, k, dtype=torch.long),
        "next": {"reward": reward[..., None].to(torch.float32), "done": ones, "terminated": ones.clone(), "state_value": torch.zeros(b, k, 1)},
    }, batch_size=[b])


def online_transitions(batch: TensorDict) -> TensorDict:
    """(B,) collected transitions (``aer.learning.replay.expand``d) as B states of one push each (K = 1):
    ``height``, ``target_mask``, ``push`` (B, 1) the action, ``action`` (B, 1) zeros, and under ``next`` the
    next ``height``, ``target_mask``, ``action_mask``, the (B, 1, 1) ``reward``, ``done``, ``terminated`` and
    ``state_value`` 0 (at gamma 0 the target is the reward; at gamma > 0 the value estimator's network
    writes the next state's value over it)."""
    b = batch.shape[0]
    nxt = batch["next"]
    return TensorDict({
        "height": batch["height"], "target_mask": batch["target_mask"], "push": batch["action"].reshape(b, 1),
        "action": torch.zeros(b, 1, dtype=torch.long),
        "next": {"height": nxt["height"], "target_mask": nxt["target_mask"], "action_mask": nxt["action_mask"],
                 **{key: nxt[key].reshape(b, 1, 1) for key in ("reward", "done", "terminated")}, "state_value": torch.zeros(b, 1, 1)},
    }, batch_size=[b])


def ranking_loss(q: torch.Tensor, gain: torch.Tensor, ranked: torch.Tensor, kind: RankLoss = "pairwise", margin: float = 0.02,
                 sharpness: float = 10.0, temperature: float = 0.05) -> tuple[torch.Tensor, int]:
    """The ranking term over (B, K) Q values of the ``ranked`` (B, K) entries of each group, against their
    (B, K) visibility ``gain`` (fractions). Returns the loss and the pairs (pairwise) or groups (listwise) it counts.

    - ``pairwise`` (RankNet): for two ranked pushes of a group whose gains differ by more than ``margin``,
      -log sigmoid(``sharpness`` (Q_better - Q_worse)), weighted by the gain gap (at most 1 at 0.3).
    - ``listwise`` (ListNet): per group with at least two ranked pushes, the cross-entropy from
      softmax(gain / ``temperature``) to softmax(``sharpness`` Q) over them.
    - ``best_margin`` (a hinge on the best push): per group, its best ranked push's Q must exceed each other
      ranked push's by their gain gap when that gap is above ``margin``: mean of relu(gap - (Q_best - Q_other)).
    """
    if kind == "best_margin":
        best = torch.where(ranked, gain, -torch.inf).argmax(1, keepdim=True)
        gap = gain.gather(1, best) - gain
        pairs = ranked & (gap > margin)
        if not pairs.any():
            return q.sum() * 0.0, 0
        return F.relu(gap - (q.gather(1, best) - q))[pairs].mean(), int(pairs.sum())
    if kind == "listwise":
        lists = ranked.sum(1) >= 2
        if not lists.any():
            return q.sum() * 0.0, 0
        hidden = torch.finfo(q.dtype).min
        target = torch.softmax(torch.where(ranked, gain / temperature, hidden)[lists], 1)
        log_p = torch.log_softmax(torch.where(ranked, sharpness * q, hidden)[lists], 1)
        return -(target * torch.where(ranked[lists], log_p, 0.0)).sum(1).mean(), int(lists.sum())
    both = ranked[:, :, None] & ranked[:, None, :]
    gap = gain[:, :, None] - gain[:, None, :]
    pairs = both & (gap > margin)
    if not pairs.any():
        return q.sum() * 0.0, 0
    weight = (gap[pairs] / 0.3).clamp(max=1.0)
    return (weight * F.softplus(-sharpness * (q[:, :, None] - q[:, None, :])[pairs])).sum() / weight.sum(), int(pairs.sum())


class GroupLoss(nn.Module):
    """DQNLoss on the pushes out of B states, plus the weighted ranking term.

    ``forward(transitions, gain=None, executed=None, moved=None)``: ``transitions`` from :func:`group_transitions`
    (gamma 0) or :func:`online_transitions` (gamma > 0); ``gain``, ``executed`` and ``moved`` (B, K) as in
    ``aer.learning.push_groups.GROUP_KEYS`` (None: no ranking; every push weighs 1). With ``moved``, the
    Huber term of a push that moved nothing weighs ``still_weight`` (MORE's near-zero weight on them). Returns a TensorDict: ``loss`` (the sum to
    minimise), ``loss_td`` (DQNLoss's Huber, mean over fitted pushes), ``loss_rank`` and ``pairs``; DQNLoss
    also writes each push's squared TD error into ``transitions['td_error']`` (B, K, 1).

    With gamma > 0, ``self.dqn`` holds a target network (``delay_value``): step a TorchRL target updater
    (``HardUpdate(loss.dqn, ...)``) after each update.
    """

    def __init__(self, net: PushFCN, *, gamma: float = 0.0, rank_weight: float = 1.0, rank_loss: RankLoss = "pairwise", rank_margin: float = 0.02,
                 rank_sharpness: float = 10.0, listwise_temperature: float = 0.05, still_weight: float = 1.0):
        super().__init__()
        from torchrl.objectives import DQNLoss
        from torchrl.objectives.value import TD0Estimator

        self.dqn = DQNLoss(group_q_network(net), loss_function="smooth_l1", delay_value=gamma > 0, action_space="categorical", reduction="none")
        self.dqn.make_value_estimator(TD0Estimator(gamma=gamma, value_network=next_value_network(net) if gamma > 0 else None))
        self.rank_weight, self.rank_loss, self.rank_margin = rank_weight, rank_loss, rank_margin
        self.rank_sharpness, self.listwise_temperature, self.still_weight = rank_sharpness, listwise_temperature, still_weight
        self._q: torch.Tensor | None = None
        # DQNLoss runs the value network on a copy of the batch: keep the (B, K, 1) Q it computes for the ranking
        self.dqn.value_network.module.register_forward_hook(lambda module, inputs, output: setattr(self, "_q", output))

    def forward(self, transitions: TensorDict, gain: torch.Tensor | None = None, executed: torch.Tensor | None = None,
                moved: torch.Tensor | None = None) -> TensorDict:
        fitted = transitions["push"] >= 0
        huber = self.dqn(transitions)["loss"].reshape(fitted.shape)
        weight = torch.ones_like(huber) if moved is None else torch.where(moved, 1.0, self.still_weight).to(huber.dtype)
        td = (weight * huber)[fitted].sum() / weight[fitted].sum().clamp(min=1e-12)
        if gain is None or self.rank_weight == 0:
            rank, pairs = td * 0.0, 0
        else:
            q = self._q[..., 0]
            rank, pairs = ranking_loss(q, gain, fitted & executed, self.rank_loss, self.rank_margin, self.rank_sharpness, self.listwise_temperature)
        return TensorDict(loss=td + self.rank_weight * rank, loss_td=td.detach(), loss_rank=rank.detach(), pairs=torch.tensor(pairs))
