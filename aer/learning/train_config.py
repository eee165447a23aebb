"""The settings of one DQN training run (:class:`TrainConfig`).

The defaults are the trained preset, ``configs/train.yaml`` (``tests/learning/test_train.py``
holds them equal), so code that builds ``TrainConfig()`` (the benchmark, the studies) measures the
configuration that was trained.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from aer import seeds
from aer.config import check
from aer.episode.config import EpisodeConfig
from aer.learning.exploration import ExplorationConfig
from aer.learning.fcn import FCNConfig
from aer_tasks.clutter import ClutterConfig

VALIDATION_SCENES = 6
"""Scenes per validation round: the first of :data:`aer.seeds.VALIDATION`."""


def training_episode() -> EpisodeConfig:
    """The training episodes: scenes that need exploring only (targets drawn 1-90 % visible, solved
    scenes skipped), otherwise the paper's episode."""
    return EpisodeConfig(task=ClutterConfig(target_visibility_range=(0.01, 0.9)), skip_solved_scenes=True)


@dataclass(frozen=True)
class TrainConfig:
    """One DQN training run (``configs/train.yaml``; ``configs/train_debug.yaml`` for a smoke run)."""

    name: str = "train"
    """Run name: the folder is ``<runs_root>/<name>__<seed>__<time>/``."""
    seed: int = 0
    """Seeds torch, numpy and the exploration; training scenes start at ``first_seed``."""
    first_seed: int = seeds.TRAINING.first
    """First training scene seed, in :data:`aer.seeds.TRAINING` (never a test or validation scene)."""
    total_transitions: int = 2500
    """Training stops at the first episode end at or after this many transitions (pushes)."""
    learning_starts: int = 64
    """Transitions collected before the first update."""
    updates_per_transition: int = 2
    """Gradient updates after each collected transition (once learning has started)."""
    batch_size: int = 8
    """Transitions per update."""
    lr: float = 1.0e-4
    """Adam learning rate."""
    gamma: float = 0.5
    """Discount (VPG and its successors use 0.5)."""
    target_update_interval: int = 100
    """Updates between hard copies of the online network into the target network."""
    buffer_size: int = 5000
    """Replay capacity, transitions (about 0.5 MB each on disk)."""
    priority_alpha: float = 0.6
    """Prioritised replay exponent."""
    priority_beta: float = 0.4
    """Importance-sampling exponent."""
    augment_rotations: bool = True
    """With ``network.directions='channels'``, rotate each sampled transition by a random k x 22.5 deg."""
    checkpoint_every_episodes: int = 20
    """Episodes between checkpoints (one is also written when training stops)."""
    qmap_every: int = 200
    """Transitions between Q-map images (``qmaps/``); 0 turns them off."""
    validate_every: int = 500
    """Transitions between validation rounds; 0 turns them off."""
    validation_seeds: tuple[int, ...] = tuple(seeds.VALIDATION.seeds(VALIDATION_SCENES))
    """Scenes of each validation round (greedy pushes, exploration only), in :data:`aer.seeds.VALIDATION`.
    They run in the training process: resets are reproducible in a long-lived process."""
    replay_from: Path | None = None
    """A finished run folder whose stored transitions (those its ``checkpoint.pt`` holds) fill this run's
    replay buffer at its start, with its ``transitions.jsonl``; the counters start at its transitions and
    episodes. ``None``: the buffer starts empty."""
    init_model: Path | None = None
    """A ``model.pt`` (or run folder) whose weights the online and target networks start from; ``None``:
    fresh weights."""
    offline_updates: int = 0
    """Updates on the replay buffer before any collection (offline DQN on ``replay_from``'s transitions).
    Collection follows only while fewer than ``total_transitions`` are stored."""
    offline_checkpoint_every: int = 500
    """Offline updates between checkpoints; each is followed by a validation round when ``validate_every``
    is not 0 (logged as ``offline/*`` against the update count)."""
    stop_after_episodes: int = 0
    """Stop (with a checkpoint) after this many episodes of this invocation; 0: no limit (tests, sessions)."""
    resume: Path | None = None
    """Run folder to continue (its ``checkpoint.pt``); the other fields must match its config."""
    runs_root: Path = Path("runs")
    """Where run folders are created."""
    wandb: bool = True
    """Log to wandb (offline, into ``wandb_offline/``) besides the CSV."""
    network: FCNConfig = field(default_factory=FCNConfig)
    """The Q-network."""
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    """Exploration schedule and mix."""
    episode: EpisodeConfig = field(default_factory=training_episode)
    """Scenes, perception, skills and reward of the training episodes."""

    def __post_init__(self):
        check(self.total_transitions >= 1 and self.learning_starts >= 1, "total_transitions", "must be >= 1")
        check(self.batch_size >= 1 and self.updates_per_transition >= 0, "batch_size", "batch_size >= 1, updates_per_transition >= 0")
        check(self.lr > 0, "lr", f"must be > 0, got {self.lr}")
        check(0 <= self.gamma < 1, "gamma", f"must be in [0, 1), got {self.gamma}")
        check(self.buffer_size >= self.batch_size, "buffer_size", "must hold at least one batch")
        check(self.target_update_interval >= 1 and self.checkpoint_every_episodes >= 1, "target_update_interval", "must be >= 1")
        check(self.offline_updates >= 0 and self.offline_checkpoint_every >= 1, "offline_updates", "offline_updates >= 0, offline_checkpoint_every >= 1")
        check(self.episode.skip_solved_scenes, "episode.skip_solved_scenes", "training needs scenes that need exploration: set it true")
