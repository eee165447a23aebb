"""DQN training of the push FCN with TorchRL: the pieces, assembled in a fixed order, and the loop.

Order (as in TorchRL's DQN examples): env -> model -> exploration -> buffer -> loss -> target updater ->
optimizer -> logger -> collector -> loop. The loop is small functions: collect, store, update, log,
validate, checkpoint.

- env: :class:`aer.episode.env.AEReorientEnv` with ``skip_solved_scenes`` (one transition = one push), training
  scenes from ``first_scene_seed`` (far from the table's seeds 0-99 and 100000+ and from validation's).
- model: :class:`aer.learning.fcn.PushFCN` inside a TorchRL ``QValueActor`` that masks invalid pushes.
- exploration: :class:`MixedExploration`, epsilon-greedy over the action mask with a linear schedule;
  an exploring step takes the heuristic push with probability ``heuristic_fraction``, else a random valid one.
- buffer: ``TensorDictPrioritizedReplayBuffer`` over ``LazyMemmapStorage`` in the run folder; heights are
  stored as float16, masks as bits (:func:`compact` / :func:`expand`), Q maps never.
- loss: TorchRL's ``DQNLoss`` (Huber, TD(0) with ``gamma``, target network), priorities from its td_error;
  with ``directions='channels'`` each sampled batch is rotated by random multiples of 22.5 deg.
- target updater: ``HardUpdate`` every ``target_update_interval`` updates.
- logger: TorchRL's ``CSVLogger`` and ``WandbLogger(offline=True)`` into ``wandb_offline/``; every update's
  loss and sampled indices also go to ``updates.jsonl`` (what the resume test compares).

Offline refit: a run may start from another run's model (``init_model``) and replay buffer
(``replay_from``) and make ``offline_updates`` updates on those transitions before it collects any
(``configs/train_refit.yaml``); collection then continues only up to ``total_transitions``.

Checkpoints and resume: the whole state (model, target, optimizer, buffer, exploration, RNGs, counters, the
env's next scene seed and RNG) is written at episode ends (offline: every ``offline_checkpoint_every``
updates): the buffer's state to a new folder, the rest to a file renamed over ``checkpoint.pt``, which
names the folder; a half-written checkpoint never replaces a good one. The buffer's state is its sampler,
writer and stored count; the transitions themselves stay in ``buffer_storage/`` while the writes before
the next checkpoint cannot reach them, and are copied along only when they can
(:func:`in_place_checkpointer`). SIGINT/SIGTERM finish the running episode (at most ``max_pushes``
pushes) or offline update, write a checkpoint and exit; ``resume`` continues the run in its folder
exactly where it stopped.
"""

from __future__ import annotations

import json
import logging
import random
import shutil
import signal
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential

from aer.config import check, load_config
from aer.episode.env import AEReorientEnv, EpisodeConfig
from aer.learning.fcn import FCNConfig, PushFCN, rotate_transition
from aer.geometry import NUM_DIRECTIONS, ROI

log = logging.getLogger("aer.learning.train")
CHECKPOINT = "checkpoint.pt"
OBS_KEYS = ("height", "target_mask", "action_mask", "visibility")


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


@dataclass(frozen=True)
class TrainConfig:
    """One DQN training run (``configs/train.yaml``; ``configs/train_debug.yaml`` for a smoke run)."""

    name: str = "train"
    """Run name: the folder is ``<runs_root>/<name>__<seed>__<time>/``."""
    seed: int = 0
    """Seeds torch, numpy and the exploration; training scenes start at ``first_scene_seed``."""
    first_scene_seed: int = 200_000
    """First training scene seed (Table 1 uses 0-99, the challenging scenes 100000+, validation 300000+)."""
    total_transitions: int = 3000
    """Training stops at the first episode end at or after this many transitions (pushes)."""
    learning_starts: int = 64
    """Transitions collected before the first update."""
    updates_per_transition: int = 1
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
    checkpoint_every_episodes: int = 5
    """Episodes between checkpoints (one is also written when training stops)."""
    qmap_every: int = 200
    """Transitions between Q-map images (``qmaps/``); 0 turns them off."""
    validate_every: int = 500
    """Transitions between validation rounds; 0 turns them off."""
    validation_seeds: tuple[int, ...] = (300_000, 300_001, 300_002, 300_003, 300_004, 300_005)
    """Scenes of each validation round (greedy pushes, exploration only, fresh process not needed: resets
    are reproducible in a long-lived process)."""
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
    episode: EpisodeConfig = field(default_factory=lambda: EpisodeConfig(skip_solved_scenes=True, target_visibility_range=(0.01, 0.9)))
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


# --------------------------------------------------------------------------- exploration
class MixedExploration(TensorDictModuleBase):
    """Replaces the greedy ``action`` by an exploring one with probability epsilon (linear schedule,
    advanced by :meth:`step`): the heuristic push with probability ``heuristic_fraction``, else a uniformly
    drawn valid push. Draws from its own ``torch.Generator`` (checkpointed)."""

    in_keys = ["action", "action_mask", "height", "target_mask"]
    out_keys = ["action"]

    def __init__(self, config: ExplorationConfig, seed: int):
        super().__init__()
        self.config = config
        self.generator = torch.Generator().manual_seed(seed)
        self.register_buffer("steps", torch.zeros((), dtype=torch.int64))

    @property
    def eps(self) -> float:
        c = self.config
        return c.eps_start + (c.eps_end - c.eps_start) * min(1.0, int(self.steps) / c.anneal_transitions)

    def step(self, transitions: int = 1) -> None:
        self.steps += transitions

    def forward(self, td: TensorDict) -> TensorDict:
        from aer.learning.policies import heuristic_push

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


# --------------------------------------------------------------------------- compact replay storage
def compact(batch: TensorDict) -> TensorDict:
    """Transitions as stored: heights float16, target masks bool, action masks packed to bits; no Q maps."""
    out = TensorDict({"action": batch["action"]}, batch.shape)
    for prefix in ((), ("next",)):
        src = batch[prefix] if prefix else batch
        out[prefix + ("height",)] = src["height"].to(torch.float16)
        out[prefix + ("target_mask",)] = src["target_mask"] > 0.5
        out[prefix + ("action_mask",)] = torch.from_numpy(np.packbits(src["action_mask"].numpy(), axis=-1))
        out[prefix + ("visibility",)] = src["visibility"]
    for key in ("reward", "done", "terminated", "truncated"):
        out["next", key] = batch["next", key]
    return out


def expand(stored: TensorDict) -> TensorDict:
    """Inverse of :func:`compact` (float32 heights and masks, bool action masks)."""
    out = stored.clone()
    n = NUM_DIRECTIONS * ROI * ROI
    for prefix in ((), ("next",)):
        out[prefix + ("height",)] = stored[prefix + ("height",)].to(torch.float32)
        out[prefix + ("target_mask",)] = stored[prefix + ("target_mask",)].to(torch.float32)
        bits = np.unpackbits(stored[prefix + ("action_mask",)].numpy(), axis=-1, count=n)
        out[prefix + ("action_mask",)] = torch.from_numpy(bits.astype(bool))
    return out


def in_place_checkpointer(max_writes_between: int):
    """A TorchRL storage checkpointer for the run folder's ``LazyMemmapStorage`` that leaves the stored
    transitions in the storage's own memmap files (``buffer_storage/``) and writes only their count,
    instead of copying the whole storage at each checkpoint (5000 slots: 2.4 GB, about 20 s, a sixth of
    training's wall time).

    The writer fills slots in order, so the slots a checkpoint holds stay untouched until the next one as
    long as ``len + max_writes_between <= max_size`` (``max_writes_between``: the most transitions between
    two checkpoints). When that does not hold, the checkpoint copies the storage as TorchRL's does, and
    :meth:`loads` reads either kind. The memmap files are shared mappings, so a killed process loses
    nothing written to them.
    """
    from torchrl.data.replay_buffers.checkpointers import TensorStorageCheckpointer

    class InPlaceCheckpointer(TensorStorageCheckpointer):
        def dumps(self, storage, path):
            if not storage.initialized or len(storage) + max_writes_between > storage.max_size:
                return super().dumps(storage, path)
            Path(path).mkdir(exist_ok=True)
            self._write_metadata(Path(path), {"in_place": True}, is_pytree=False, length=len(storage))

        def loads(self, storage, path):
            length, in_place = _stored_length(Path(path))
            if not in_place:
                return super().loads(storage, path)
            storage._storage = TensorDict.load_memmap(storage.scratch_dir)
            storage.initialized = True
            storage._len = length

    return InPlaceCheckpointer()


def _stored_length(storage_checkpoint: Path) -> tuple[int, bool]:
    """(transitions stored, whether they stayed in place in ``buffer_storage/``) of a buffer checkpoint's
    ``storage/`` folder, from its metadata (:func:`in_place_checkpointer`)."""
    metadata = json.loads((storage_checkpoint / "storage_metadata.json").read_text())
    return metadata["len"], bool(metadata["metadata"].get("in_place"))


# --------------------------------------------------------------------------- assembly
@dataclass
class Trainer:
    """Every piece of one run and its counters (``state_dict``/``load_state_dict`` for checkpoints)."""

    config: TrainConfig
    run_dir: Path
    env: AEReorientEnv
    actor: TensorDictModule
    exploration: MixedExploration
    buffer: object
    loss: object
    target_updater: object
    optimizer: torch.optim.Optimizer
    loggers: list
    augment_generator: torch.Generator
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


def build(config: TrainConfig, run_dir: Path) -> Trainer:
    """Make every piece, in the order of the module docstring."""
    from torchrl.data import LazyMemmapStorage, TensorDictPrioritizedReplayBuffer
    from torchrl.modules import QValueActor
    from torchrl.objectives import DQNLoss, HardUpdate

    torch.manual_seed(config.seed)
    np.random.seed(config.seed)
    random.seed(config.seed)
    env = AEReorientEnv(config.episode, seed=config.first_scene_seed)
    net = PushFCN(config.network)
    actor = QValueActor(
        TensorDictModule(net, in_keys=["height", "target_mask"], out_keys=["action_value"]),
        in_keys=["height", "target_mask"], spec=env.action_spec, action_mask_key="action_mask",
    )
    exploration = MixedExploration(config.exploration, seed=config.seed + 1)
    buffer = TensorDictPrioritizedReplayBuffer(
        alpha=config.priority_alpha, beta=config.priority_beta, priority_key="td_error",
        storage=LazyMemmapStorage(config.buffer_size, scratch_dir=run_dir / "buffer_storage", existsok=True),
        batch_size=config.batch_size, generator=torch.Generator().manual_seed(config.seed + 2),
    )
    steps_per_episode = config.episode.max_pushes + config.episode.max_unplannable_pushes  # at most
    buffer.storage.checkpointer = in_place_checkpointer(config.checkpoint_every_episodes * steps_per_episode)
    loss = DQNLoss(actor, loss_function="smooth_l1", delay_value=True, action_space=env.action_spec)
    loss.make_value_estimator(gamma=config.gamma)
    target_updater = HardUpdate(loss, value_network_update_interval=config.target_update_interval)
    optimizer = torch.optim.Adam(loss.parameters(), lr=config.lr)
    return Trainer(
        config, run_dir, env, actor, exploration, buffer, loss, target_updater, optimizer, _make_loggers(config, run_dir),
        augment_generator=torch.Generator().manual_seed(config.seed + 3),
    )


def _make_loggers(config: TrainConfig, run_dir: Path) -> list:
    from torchrl.record.loggers import CSVLogger

    loggers = [CSVLogger(exp_name="metrics", log_dir=str(run_dir))]
    if config.wandb:
        import os

        from torchrl.record.loggers import WandbLogger

        os.environ.setdefault("WANDB_SILENT", "true")
        Path("wandb_offline").mkdir(exist_ok=True)
        loggers.append(WandbLogger(exp_name=run_dir.name, offline=True, save_dir="wandb_offline", project="ae-reorient"))
    return loggers


# --------------------------------------------------------------------------- the loop
def train(config: TrainConfig, progress: bool = True) -> Path:
    """Run (or resume) training: offline updates on the buffer (``offline_updates``), then collection up
    to ``total_transitions``. Returns the run folder (``checkpoint.pt``, ``model.pt``, metrics, Q maps)."""
    _check_sources(config)
    run_dir = _open_run_dir(config)
    trainer = build(config, run_dir)
    if config.resume is not None:
        _load_checkpoint(trainer, run_dir / CHECKPOINT)
    else:
        _start_from(trainer)
    stop = _StopFlag()
    _train_offline(trainer, stop, progress)
    if trainer.transitions < config.total_transitions and not stop.requested:
        _collect_and_train(trainer, stop, progress)
    if trainer.checkpointed != (trainer.transitions, trainer.updates):
        save_checkpoint(trainer)
    trainer.env.close()
    stop.restore()
    return run_dir


def _check_sources(config: TrainConfig) -> None:
    """The runs and models a run starts from exist (checked here, not in the config: a run's config.yaml
    stays loadable where its sources are gone, and presets leave them to the command line)."""
    check(config.offline_updates == 0 or config.replay_from is not None, "replay_from",
          "offline_updates need a run folder to learn from: give --replay_from runs/<a run of scripts/train.py>")
    check(config.replay_from is None or (Path(config.replay_from) / CHECKPOINT).is_file(), "replay_from",
          f"{config.replay_from} has no {CHECKPOINT}: give a run folder written by scripts/train.py")
    check(config.init_model is None or Path(config.init_model).exists(), "init_model",
          f"{config.init_model} does not exist: give a model.pt or a run folder written by scripts/train.py")


def _collect_and_train(trainer: Trainer, stop: _StopFlag, progress: bool) -> None:
    """Collect a transition, store it, update, log; at episode ends checkpoint or stop."""
    from torchrl.collectors import Collector
    from tqdm import tqdm

    config = trainer.config
    policy = TensorDictSequential(trainer.actor, trainer.exploration)
    rngs = _rng_state(trainer)
    collector = Collector(trainer.env, policy, frames_per_batch=1, total_frames=-1)
    _set_rngs(trainer, rngs)  # the collector runs the policy once when built: that call draws nothing
    bar = tqdm(total=config.total_transitions, initial=trainer.transitions, desc="transitions", unit="push", disable=not progress)
    episodes_here = 0
    try:
        for batch in collector:
            batch = batch.reshape(-1)[0]
            _store(trainer, batch)
            for _ in range(config.updates_per_transition if trainer.transitions >= config.learning_starts else 0):
                _update(trainer)
            bar.update(1)
            _periodic(trainer)
            if bool(batch["next", "done"]):
                episodes_here += 1
                _end_episode(trainer, batch)
                if _should_stop(trainer, stop, episodes_here):
                    break
                if trainer.episodes % config.checkpoint_every_episodes == 0:
                    save_checkpoint(trainer)
    finally:
        collector.shutdown()
        bar.close()


def _start_from(trainer: Trainer) -> None:
    """A new run's starting point: ``init_model``'s weights in the online and target networks, and
    ``replay_from``'s transitions in the buffer (with its ``transitions.jsonl`` and counters)."""
    config = trainer.config
    if config.init_model is not None:
        source = load_model(config.init_model)
        check(source.config == config.network, "init_model", f"{config.init_model} has network {source.config}, this run {config.network}")
        _network(trainer).load_state_dict(source.state_dict())
        trainer.target_updater.init_()
    if config.replay_from is not None:
        stored, episodes = stored_transitions(Path(config.replay_from))
        for chunk in stored.split(250):
            trainer.buffer.extend(chunk.clone())
        trainer.transitions, trainer.episodes = len(stored), episodes
        shutil.copyfile(Path(config.replay_from) / "transitions.jsonl", trainer.run_dir / "transitions.jsonl")
        log.info("replay buffer filled with the %d transitions of %s", len(stored), config.replay_from)


def stored_transitions(run_dir: Path) -> tuple[TensorDict, int]:
    """The transitions a run's ``checkpoint.pt`` holds (memory-mapped, stored form: :func:`compact`) and
    its episode count. The storage is either the checkpoint's copy or, from an in-place checkpoint
    (:func:`in_place_checkpointer`), the run's ``buffer_storage/``."""
    state = torch.load(run_dir / CHECKPOINT, weights_only=False, map_location="cpu")
    storage_dir = run_dir / state.get("buffer", "buffer") / "storage"
    length, in_place = _stored_length(storage_dir)
    return TensorDict.load_memmap(run_dir / "buffer_storage" if in_place else storage_dir)[:length], state["counters"]["episodes"]


def _train_offline(trainer: Trainer, stop: _StopFlag, progress: bool) -> None:
    """``offline_updates`` updates on the buffer as it is, no collection; validation and a checkpoint every
    ``offline_checkpoint_every`` updates. Stops early (with the checkpoint ``train`` writes) on a signal."""
    from tqdm import tqdm

    config = trainer.config
    if trainer.updates >= config.offline_updates:
        return
    bar = tqdm(total=config.offline_updates, initial=trainer.updates, desc="offline updates", unit="update", disable=not progress)
    try:
        while trainer.updates < config.offline_updates and not stop.requested:
            _update(trainer)
            bar.update(1)
            if trainer.updates % config.offline_checkpoint_every == 0 or trainer.updates == config.offline_updates:
                if config.validate_every:
                    _log(trainer, {"offline/" + k.split("/", 1)[1]: v for k, v in validate(trainer).items()}, trainer.updates)
                save_checkpoint(trainer)
    finally:
        bar.close()


def _open_run_dir(config: TrainConfig) -> Path:
    from aer.config import to_dict
    from aer.rundir import attach_log_file, make_run_dir

    if config.resume is None:
        return make_run_dir(config.name, config.seed, config, root=config.runs_root)
    run_dir = Path(config.resume)
    check((run_dir / CHECKPOINT).is_file(), "resume", f"{run_dir} has no {CHECKPOINT}: give a run folder written by scripts/train.py")
    saved = load_config(TrainConfig, run_dir / "config.yaml")
    mine, theirs = to_dict(replace(config, resume=None)), to_dict(replace(saved, resume=None))
    differ = sorted(k for k in mine if mine[k] != theirs[k] and k not in ("total_transitions", "offline_updates", "stop_after_episodes", "wandb", "runs_root"))
    check(not differ, "resume", f"the run in {run_dir} was made with other values of: {', '.join(differ)}; resume with its config.yaml")
    attach_log_file(run_dir)
    return run_dir


def _store(trainer: Trainer, batch: TensorDict) -> None:
    trainer.transitions += 1
    trainer.exploration.step()
    trainer.episode_return += float(batch["next", "reward"])
    if trainer.episode_start_visibility is None:
        trainer.episode_start_visibility = float(batch["visibility"])
    trainer.buffer.extend(compact(batch[None]))
    now = time.perf_counter()
    done = bool(batch["next", "done"])
    state = trainer.env.last_finished if done else trainer.env.state  # after a done step the env has been reset
    with (trainer.run_dir / "transitions.jsonl").open("a") as out:
        out.write(json.dumps({
            "transition": trainer.transitions, "episode": trainer.episodes + 1, "action": int(batch["action"]),
            "reward": round(float(batch["next", "reward"]), 4), "visibility": round(float(batch["visibility"]), 4),
            "next_visibility": round(float(batch["next", "visibility"]), 4), "done": done,
            "push_status": state.last_push.status if state.last_push else None,  # planner failures, ...
            "grasp_status": state.last_grasp.status if state.last_grasp else None,  # ... suction misses, drops
            "end_reason": state.end_reason if done else "",
            "wall_s": round(now - trainer.last_store_time, 2),  # since the previous transition: push, grasp, resets, updates
        }) + "\n")
    trainer.last_store_time = now


def _update(trainer: Trainer) -> None:
    config = trainer.config
    sample = trainer.buffer.sample()
    batch = expand(sample)
    if config.augment_rotations and config.network.directions == "channels":
        batch = rotate_transition(batch, torch.randint(NUM_DIRECTIONS, (batch.shape[0],), generator=trainer.augment_generator))
    loss = trainer.loss(batch)["loss"]
    trainer.optimizer.zero_grad()
    loss.backward()
    trainer.optimizer.step()
    trainer.target_updater.step()
    sample["td_error"] = batch["td_error"]
    trainer.buffer.update_tensordict_priority(sample)
    trainer.updates += 1
    indices = sample["index"].tolist()
    with (trainer.run_dir / "updates.jsonl").open("a") as out:
        out.write(json.dumps({"update": trainer.updates, "transition": trainer.transitions, "loss": loss.item(), "indices": indices}) + "\n")
    _log(trainer, {"train/loss": loss.item(), "train/epsilon": trainer.exploration.eps}, trainer.transitions)


def _end_episode(trainer: Trainer, batch: TensorDict) -> None:
    state = trainer.env.last_finished  # the collector has already reset the env: env.state is the next episode
    trainer.episodes += 1
    gain = float(batch["next", "visibility"]) - (trainer.episode_start_visibility or 0.0)
    _log(trainer, {
        "episode/return": trainer.episode_return, "episode/pushes": state.pushes,
        "episode/visibility_gain_per_push": gain / max(state.pushes, 1),
        "episode/grasped": float(state.end_reason == "grasped"), "episode/push_failures": state.pushes_failed,
        "episode/unplannable_pushes": state.unplannable_pushes,
    }, trainer.transitions)
    log.info("episode %d: %d pushes (%d refused by the planner), return %.2f, %s", trainer.episodes, state.pushes, state.unplannable_pushes, trainer.episode_return, state.end_reason)
    trainer.episode_return, trainer.episode_start_visibility = 0.0, None


def _periodic(trainer: Trainer) -> None:
    config, n = trainer.config, trainer.transitions
    if config.qmap_every and n % config.qmap_every == 0:
        _write_qmap(trainer)
    if config.validate_every and n % config.validate_every == 0:
        _log(trainer, validate(trainer), n)


def _should_stop(trainer: Trainer, stop: _StopFlag, episodes_here: int) -> bool:
    config = trainer.config
    return (
        stop.requested
        or trainer.transitions >= config.total_transitions
        or (config.stop_after_episodes > 0 and episodes_here >= config.stop_after_episodes)
    )


def _log(trainer: Trainer, values: dict, step: int) -> None:
    for logger in trainer.loggers:
        for key, value in values.items():
            logger.log_scalar(key, value, step=step)


# --------------------------------------------------------------------------- validation and Q maps
def validate(trainer: Trainer) -> dict:
    """Greedy pushes on the validation scenes (exploration only): mean visibility gain per push and the
    share of scenes whose target was grasped."""
    from aer.learning.policies import learned_push

    env, net = AEReorientEnv(trainer.config.episode, seed=0), _network(trainer)
    gains, grasped = [], []
    try:
        for seed in trainer.config.validation_seeds:
            env.set_seed(seed)
            td = env.reset()
            start = float(td["visibility"])
            while not bool(td["done"]):
                td["action"] = torch.tensor(learned_push(net, td["height"], td["target_mask"], td["action_mask"]))
                td = env.step(td)["next"]
            gains.append((float(td["visibility"]) - start) / max(env.state.pushes, 1))
            grasped.append(float(env.state.end_reason in ("grasped", "grasped_without_pushing")))
    finally:
        env.close()
    return {"validation/visibility_gain_per_push": float(np.mean(gains)), "validation/grasp_success": float(np.mean(grasped))}


def _network(trainer: Trainer) -> PushFCN:
    """The online network inside the actor (QValueActor -> TensorDictModule -> PushFCN)."""
    return trainer.actor.module[0].module


def _write_qmap(trainer: Trainer) -> None:
    """Save the current observation's heightmap and best-direction Q map side by side as a PNG."""
    import cv2

    state = trainer.env.state
    if state is None or not state.perception.target_seen:
        return
    td = trainer.env.observation()
    with torch.no_grad():
        q = _network(trainer).q_maps(td["height"], td["target_mask"])[0]
    best = q.max(0).values.numpy()
    height = td["height"][0].numpy()
    images = [(np.clip(height / 0.2, 0, 1) * 255).astype(np.uint8), ((best - best.min()) / (np.ptp(best) + 1e-9) * 255).astype(np.uint8)]
    panel = np.concatenate([cv2.applyColorMap(im[::-1], cv2.COLORMAP_VIRIDIS) for im in images], 1)
    folder = trainer.run_dir / "qmaps"
    folder.mkdir(exist_ok=True)
    cv2.imwrite(str(folder / f"qmap_{trainer.transitions:06d}.png"), panel)


# --------------------------------------------------------------------------- checkpoints
def save_checkpoint(trainer: Trainer) -> Path:
    """Write the whole training state to ``checkpoint.pt`` and the buffer to a folder it names, so a kill
    while writing leaves the previous pair intact (:func:`_commit_checkpoint`). Also writes ``model.pt``."""
    run_dir = trainer.run_dir
    buffer_name = "buffer-b" if trainer.buffer_dir == "buffer-a" else "buffer-a"  # never the one in use
    shutil.rmtree(run_dir / buffer_name, ignore_errors=True)
    trainer.buffer.dumps(run_dir / buffer_name)
    state = {
        "model": trainer.actor.state_dict(),
        "loss": trainer.loss.state_dict(),
        "optimizer": trainer.optimizer.state_dict(),
        **_rng_state(trainer),
        "target_updater_counter": trainer.target_updater.counter,
        "env": trainer.env.scene_cursor(),
        "counters": {"transitions": trainer.transitions, "updates": trainer.updates, "episodes": trainer.episodes},
        "metric_lines": {str(p.relative_to(run_dir)): _line_count(p) for p in _metric_files(run_dir)},
        "buffer": buffer_name,
    }
    _commit_checkpoint(state, run_dir)
    trainer.buffer_dir = buffer_name
    trainer.checkpointed = (trainer.transitions, trainer.updates)
    save_model(_network(trainer), trainer.config.network, run_dir / "model.pt")
    log.info("checkpoint at %d transitions, %d updates", trainer.transitions, trainer.updates)
    return run_dir / CHECKPOINT


def _commit_checkpoint(state: dict, run_dir: Path) -> None:
    """Write ``state`` beside ``checkpoint.pt`` and rename it over it: the rename is the one moment the new
    checkpoint (and the buffer folder it names) replaces the old one. Then drop the buffer folders it does
    not name: the previous one, and those of checkpoints written before the folders were named (``buffer``,
    ``buffer.tmp``, ``buffer.old``); never the replay storage itself (``buffer_storage``)."""
    tmp = run_dir / (CHECKPOINT + ".tmp")
    torch.save(state, tmp)
    tmp.replace(run_dir / CHECKPOINT)
    for name in {"buffer-a", "buffer-b", "buffer", "buffer.tmp", "buffer.old"} - {state["buffer"]}:
        shutil.rmtree(run_dir / name, ignore_errors=True)


def _load_checkpoint(trainer: Trainer, path: Path) -> None:
    """Restore the whole training state from ``path``."""
    state = torch.load(path, weights_only=False)
    trainer.actor.load_state_dict(state["model"])
    trainer.loss.load_state_dict(state["loss"])
    trainer.optimizer.load_state_dict(state["optimizer"])
    trainer.target_updater.counter = state["target_updater_counter"]
    _set_rngs(trainer, state)
    trainer.env.set_scene_cursor(state["env"])
    counters = state["counters"]
    trainer.transitions, trainer.updates, trainer.episodes = counters["transitions"], counters["updates"], counters["episodes"]
    trainer.checkpointed = (trainer.transitions, trainer.updates)
    trainer.buffer_dir = state.get("buffer", "buffer")  # 'buffer': checkpoints written before folders were named
    trainer.buffer.loads(path.parent / trainer.buffer_dir)
    _truncate_lines(path.parent / "updates.jsonl", trainer.updates)
    _truncate_lines(path.parent / "transitions.jsonl", trainer.transitions)
    for name, lines in state.get("metric_lines", {}).items():  # the CSV metrics logged after the checkpoint are redone too
        _truncate_lines(path.parent / name, lines)


def _rng_state(trainer: Trainer) -> dict:
    """The exploration schedule and every random generator but the buffer's (the buffer saves its own)."""
    return {
        "exploration": {"steps": int(trainer.exploration.steps), "generator": trainer.exploration.generator.get_state()},
        "augment_generator": trainer.augment_generator.get_state(),
        "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()},
    }


def _set_rngs(trainer: Trainer, state: dict) -> None:
    """Inverse of :func:`_rng_state` (``state`` may be a whole checkpoint)."""
    trainer.exploration.steps.fill_(state["exploration"]["steps"])
    trainer.exploration.generator.set_state(state["exploration"]["generator"])
    trainer.augment_generator.set_state(state["augment_generator"])
    torch.set_rng_state(state["rng"]["torch"])
    np.random.set_state(state["rng"]["numpy"])
    random.setstate(state["rng"]["python"])


def _metric_files(run_dir: Path) -> list[Path]:
    """The CSV logger's files (``metrics/scalars/<group>/<name>.csv``)."""
    return sorted((run_dir / "metrics").rglob("*.csv"))


def _line_count(path: Path) -> int:
    with path.open("rb") as f:
        return sum(1 for _ in f)


def _truncate_lines(path: Path, keep: int) -> None:
    """Keep the first ``keep`` lines of ``path``: updates logged after the checkpoint are redone."""
    if path.is_file():
        lines = path.read_text().splitlines(keepends=True)[:keep]
        path.write_text("".join(lines))


def save_model(net: PushFCN, network: FCNConfig, path: Path) -> None:
    """The network alone, with its architecture: what evaluation and the demo load (:func:`load_model`)."""
    from aer.config import to_dict

    tmp = path.with_name(path.name + ".tmp")
    torch.save({"network": to_dict(network), "state_dict": net.state_dict()}, tmp)
    tmp.replace(path)


def load_model(path: Path) -> PushFCN:
    """A :class:`PushFCN` from ``model.pt`` (or a training ``checkpoint.pt``'s folder), in eval mode."""
    from aer.config import ConfigError, from_dict

    path = Path(path)
    if path.is_dir():
        path = path / "model.pt"
    if not path.is_file():
        raise ConfigError(f"no model file {path}: train one with scripts/train.py or use results/learned/model.pt")
    data = torch.load(path, weights_only=False)
    if not isinstance(data, dict) or "network" not in data or "state_dict" not in data:
        raise ConfigError(f"{path} is not a model written by aer.learning.train.save_model (keys 'network', 'state_dict')")
    net = PushFCN(from_dict(FCNConfig, data["network"], source=str(path)))
    try:
        net.load_state_dict(data["state_dict"])
    except RuntimeError as err:
        raise ConfigError(f"{path} does not match its own network config: {err}") from err
    return net.eval()


class _StopFlag:
    """SIGINT/SIGTERM set ``requested``; training then stops at the end of the running episode."""

    def __init__(self):
        self.requested = False
        self._previous = {sig: signal.signal(sig, self._handle) for sig in (signal.SIGINT, signal.SIGTERM)}

    def _handle(self, signum, frame):
        log.warning("signal %d: stopping after this episode, with a checkpoint", signum)
        self.requested = True

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def run_from_cli(config: TrainConfig) -> Path:
    """Entry of ``scripts/train.py``: preflight, then train; prints where the run is."""
    from aer.preflight import preflight

    preflight(asset_set=config.episode.asset_set)
    start = time.perf_counter()
    run_dir = train(config)
    print(f"run in {run_dir} ({(time.perf_counter() - start) / 60:.1f} min this invocation)")
    return run_dir
