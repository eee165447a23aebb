"""Exploration during training: the epsilon schedule and the mix of exploring pushes.

:class:`MixedExploration` is the TorchRL module that follows the greedy actor (``TensorDictSequential(actor,
exploration)``): with probability epsilon it replaces the greedy ``action`` by the heuristic push
(probability ``heuristic_fraction``) or by a uniformly drawn valid push. Epsilon falls linearly from
``eps_start`` to ``eps_end`` over ``anneal_transitions`` transitions (:func:`epsilon`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase

from aer.config import check
from aer.geometry import ROI
from aer.learning.policies import heuristic_push


@dataclass(frozen=True)
class ExplorationConfig:
    """Epsilon-greedy over the valid pushes, mixing random and heuristic pushes."""

    eps_start: float = 1.0
    """Exploration probability at the first transition."""
    eps_end: float = 0.1
    """Exploration probability after the schedule."""
    anneal_transitions: int = 1500
    """Transitions over which epsilon falls linearly from ``eps_start`` to ``eps_end``."""
    heuristic_fraction: float = 0.5
    """Share of exploring steps that take the heuristic push instead of a random valid push."""

    def __post_init__(self):
        check(0 <= self.eps_end <= self.eps_start <= 1, "eps_start", "need 0 <= eps_end <= eps_start <= 1")
        check(self.anneal_transitions >= 1, "anneal_transitions", "must be >= 1")
        check(0 <= self.heuristic_fraction <= 1, "heuristic_fraction", "must be in [0, 1]")


def epsilon(config: ExplorationConfig, transitions: int) -> float:
    """Exploration probability after ``transitions`` collected transitions (linear, then flat)."""
    return config.eps_start + (config.eps_end - config.eps_start) * min(1.0, transitions / config.anneal_transitions)


class MixedExploration(TensorDictModuleBase):
    """Replaces the greedy ``action`` by an exploring one with probability :func:`epsilon` (advanced by
    :meth:`step`): the heuristic push with probability ``heuristic_fraction``, else a uniformly drawn valid
    push. Draws from its own ``torch.Generator`` (checkpointed with ``steps``)."""

    in_keys = ["action", "action_mask", "height", "target_mask"]
    out_keys = ["action"]

    def __init__(self, config: ExplorationConfig, seed: int):
        super().__init__()
        self.config = config
        self.generator = torch.Generator().manual_seed(seed)
        self.register_buffer("steps", torch.zeros((), dtype=torch.int64))

    @property
    def eps(self) -> float:
        """The current exploration probability."""
        return epsilon(self.config, int(self.steps))

    def step(self, transitions: int = 1) -> None:
        """Advance the schedule by ``transitions`` collected transitions."""
        self.steps += transitions

    def forward(self, td: TensorDict) -> TensorDict:
        if float(torch.rand((), generator=self.generator)) >= self.eps:
            return td
        mask = td["action_mask"].reshape(-1)
        if float(torch.rand((), generator=self.generator)) < self.config.heuristic_fraction:
            rng = np.random.default_rng(int(torch.randint(2**31, (), generator=self.generator)))
            action = heuristic_push(td["height"].reshape(1, ROI, ROI), td["target_mask"].reshape(1, ROI, ROI), mask, rng)
        else:
            valid = torch.nonzero(mask).reshape(-1)
            action = int(valid[torch.randint(valid.numel(), (), generator=self.generator)])
        td["action"] = torch.full_like(td["action"], action)
        return td
