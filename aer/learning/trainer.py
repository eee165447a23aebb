"""The pieces of one training run, assembled in TorchRL's DQN order (:func:`build`), and its counters.

env -> model -> exploration -> buffer -> loss -> target updater -> optimizer -> logger, then the collector
(made by the loop, :func:`aer.learning.train.train`, once the run's start state is in place: building
it resets the env, which draws the first scene).

- env: :class:`aer.episode.env.AEReorientEnv` with ``skip_solved_scenes`` (one transition = one push),
  scenes from ``first_seed`` on (:data:`aer.seeds.TRAINING`).
- model: :class:`aer.learning.fcn.PushFCN` inside a TorchRL ``QValueActor`` that masks invalid pushes.
- exploration: :class:`aer.learning.exploration.MixedExploration` after the actor.
- buffer: ``TensorDictPrioritizedReplayBuffer`` over ``LazyMemmapStorage`` in the run folder, transitions
  in :func:`aer.learning.replay.compact` form, checkpointed in place.
- loss: :class:`aer.learning.push_loss.GroupLoss`, pre-training's loss (TorchRL's ``DQNLoss``: Huber,
  TD(0) with ``gamma``, target network) on transitions as states of one push; priorities from its td_error.
- target updater: ``HardUpdate`` every ``target_update_interval`` updates (none at gamma 0).
- optimizer: Adam.
- logger: TorchRL's ``CSVLogger`` and ``WandbLogger(offline=True)`` into ``wandb_offline/``.
"""

from __future__ import annotations

import os
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tensordict.nn import TensorDictModule

from aer.episode.env import AEReorientEnv
from aer.learning.exploration import MixedExploration
from aer.learning.fcn import PushFCN
from aer.learning.push_loss import GroupLoss
from aer.learning.replay import in_place_checkpointer
from aer.learning.train_config import TrainConfig


@dataclass
class Trainer:
    """Every piece of one run and its counters (:mod:`aer.learning.checkpoint` saves and restores them)."""

    config: TrainConfig
    run_dir: Path
    env: AEReorientEnv
    actor: TensorDictModule
    exploration: MixedExploration
    buffer: object
    """TorchRL ``TensorDictPrioritizedReplayBuffer`` of :func:`aer.learning.replay.compact` transitions."""
    loss: GroupLoss
    """DQNLoss on one push per state (``loss.dqn`` holds the target network)."""
    target_updater: object | None
    """TorchRL ``HardUpdate`` of ``loss.dqn``; None at gamma 0 (no target network)."""
    optimizer: torch.optim.Optimizer
    loggers: list
    """TorchRL loggers (CSV, and wandb offline when ``config.wandb``)."""
    augment_generator: torch.Generator
    """Draws the rotation of each sampled transition (``augment_rotations``)."""
    transitions: int = 0
    updates: int = 0
    episodes: int = 0
    episode_return: float = 0.0
    episode_start_visibility: float | None = None
    buffer_dir: str | None = None
    """The run folder's buffer folder named by the current checkpoint (None before the first)."""
    checkpointed: tuple[int, int] | None = None
    """(transitions, updates) of the checkpoint last written or loaded (None before the first)."""
    last_store_time: float = field(default_factory=time.perf_counter)
    """``time.perf_counter()`` when the previous transition was stored, seconds."""

    @property
    def network(self) -> PushFCN:
        """The online network inside the actor (QValueActor -> TensorDictModule -> PushFCN)."""
        return self.actor.module[0].module

    def log(self, values: dict[str, float], step: int) -> None:
        """Send scalars to every logger at ``step`` (transitions, or updates for ``offline/*``)."""
        for logger in self.loggers:
            for key, value in values.items():
                logger.log_scalar(key, value, step=step)


def build(config: TrainConfig, run_dir: Path) -> Trainer:
    """Make every piece of a run in TorchRL's DQN order, from fresh weights and an empty buffer (the loop
    then loads a checkpoint or a run to start from)."""
    from torchrl.data import LazyMemmapStorage, TensorDictPrioritizedReplayBuffer
    from torchrl.modules import QValueActor
    from torchrl.objectives import HardUpdate

    # Global RNGs first: the network's initial weights come from torch's.
    torch.manual_seed(config.seed)
    np.random.seed(config.seed)
    random.seed(config.seed)

    # env: one step is one push; the scene seeds advance from first_seed.
    env = AEReorientEnv(config.episode, seed=config.first_seed)

    # model: Q over every push; the actor's argmax ignores pushes the action mask forbids.
    net = PushFCN(config.network)
    actor = QValueActor(
        TensorDictModule(net, in_keys=["height", "target_mask"], out_keys=["action_value"]),
        in_keys=["height", "target_mask"], spec=env.action_spec, action_mask_key="action_mask",
    )

    # exploration: its own generator, so exploring draws do not shift the others.
    exploration = MixedExploration(config.exploration, seed=config.seed + 1)

    # buffer: prioritised, memory-mapped in the run folder; a checkpoint copies the storage only when the
    # writes until the next checkpoint (at most max_pushes + max_unplannable_pushes per episode) could
    # reach the slots it holds.
    buffer = TensorDictPrioritizedReplayBuffer(
        alpha=config.priority_alpha, beta=config.priority_beta, priority_key="td_error",
        storage=LazyMemmapStorage(config.buffer_size, scratch_dir=run_dir / "buffer_storage", existsok=True),
        batch_size=config.batch_size, generator=torch.Generator().manual_seed(config.seed + 2),
    )
    steps_per_episode = config.episode.max_pushes + config.episode.max_unplannable_pushes
    buffer.storage.checkpointer = in_place_checkpointer(config.checkpoint_every_episodes * steps_per_episode)

    # loss: pre-training's DQNLoss, here with gamma > 0 and a delayed (target) value network; no ranking
    # (one push per state).
    loss = GroupLoss(net, gamma=config.gamma, rank_weight=0.0)

    # target updater: only with gamma > 0; at gamma 0 a push's target is its reward, and DQNLoss keeps no
    # target network to update.
    target_updater = HardUpdate(loss.dqn, value_network_update_interval=config.target_update_interval) if config.gamma > 0 else None

    # optimizer
    optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)

    # logger
    loggers = make_loggers(config.wandb, run_dir)

    return Trainer(
        config, run_dir, env, actor, exploration, buffer, loss, target_updater, optimizer, loggers,
        augment_generator=torch.Generator().manual_seed(config.seed + 3),
    )


def make_loggers(wandb: bool, run_dir: Path) -> list:
    """CSV metrics in ``run_dir/metrics/``; with ``wandb`` also an offline wandb run in ``wandb_offline/``."""
    from torchrl.record.loggers import CSVLogger

    loggers = [CSVLogger(exp_name="metrics", log_dir=str(run_dir))]
    if wandb:
        from torchrl.record.loggers import WandbLogger

        os.environ.setdefault("WANDB_SILENT", "true")
        Path("wandb_offline").mkdir(exist_ok=True)
        loggers.append(WandbLogger(exp_name=run_dir.name, offline=True, save_dir="wandb_offline", project="ae-reorient"))
    return loggers
