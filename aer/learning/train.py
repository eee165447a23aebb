"""DQN training of the push FCN: the loop that drives the pieces :func:`aer.learning.trainer.build` makes.

:func:`train` opens (or resumes) a run folder, builds the pieces, restores a checkpoint or a run to start
from, then runs two phases, each of small steps:

- offline (``offline_updates`` > 0, ``configs/train_refit.yaml``): updates on the buffer as it is, no
  collection; validation and a checkpoint every ``offline_checkpoint_every`` updates;
- collection, up to ``total_transitions``: collect one transition with TorchRL's ``Collector`` (actor +
  exploration), extend the buffer with it (:func:`_extend`), update ``updates_per_transition`` times
  (:func:`_update`), evaluate on schedule (Q maps, validation: :func:`_evaluate`), and at episode ends
  log the episode and checkpoint every ``checkpoint_every_episodes`` episodes.

An offline refit starts from another run's model (``init_model``) and replay buffer (``replay_from``).
Every update's loss and sampled indices go to ``updates.jsonl`` and every transition to
``transitions.jsonl`` (what the resume tests compare). SIGINT/SIGTERM finish the running episode (at most
``max_pushes + max_unplannable_pushes`` pushes) or offline update, write a checkpoint and exit;
``resume`` continues the run in its folder exactly where it stopped (:mod:`aer.learning.checkpoint`).
With ``augment_rotations`` and ``network.directions='channels'``, each sampled batch is rotated by random
multiples of 22.5 deg (:func:`aer.learning.fcn.rotate_transition`).
"""

from __future__ import annotations

import json
import logging
import shutil
import signal
import time
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential

from aer.config import check
from aer.geometry import NUM_DIRECTIONS
from aer.learning.checkpoint import CHECKPOINT, load_checkpoint, rng_state, save_checkpoint, set_rngs, stored_transitions
from aer.learning.fcn import rotate_transition
from aer.learning.model_io import load_model
from aer.learning.push_loss import online_transitions
from aer.learning.replay import compact, expand
from aer.learning.train_config import TrainConfig
from aer.learning.trainer import Trainer, build
from aer.learning.validation_rounds import validate, write_qmap

log = logging.getLogger(__name__)
RESUMABLE_CHANGES = ("total_transitions", "offline_updates", "stop_after_episodes", "wandb", "runs_root")
"""Fields a resumed run may set differently from its saved config (budgets and where logs go)."""


def train(config: TrainConfig, progress: bool = True) -> Path:
    """Run (or resume) training: offline updates on the buffer (``offline_updates``), then collection up
    to ``total_transitions``. Returns the run folder (``checkpoint.pt``, ``model.pt``, metrics, Q maps)."""
    _check_sources(config)
    run_dir = open_run_dir(config)
    trainer = build(config, run_dir)
    if config.resume is not None:
        load_checkpoint(trainer, run_dir / CHECKPOINT)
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


def run_from_cli(config: TrainConfig) -> Path:
    """Entry of ``scripts/train.py``: preflight, then train; prints where the run is."""
    from aer.preflight import preflight

    preflight(asset_set=config.episode.task.asset_set)
    start = time.perf_counter()
    run_dir = train(config)
    print(f"run in {run_dir} ({(time.perf_counter() - start) / 60:.1f} min this invocation)")
    return run_dir


# --------------------------------------------------------------------------- the run's start
def _check_sources(config: TrainConfig) -> None:
    """The runs and models a run starts from exist (checked here, not in the config: a run's config.yaml
    stays loadable where its sources are gone, and presets leave them to the command line)."""
    check(config.offline_updates == 0 or config.replay_from is not None, "replay_from",
          "offline_updates need a run folder to learn from: give --replay-from runs/<a run of scripts/train.py>")
    check(config.replay_from is None or (Path(config.replay_from) / CHECKPOINT).is_file(), "replay_from",
          f"{config.replay_from} has no {CHECKPOINT}: give a run folder written by scripts/train.py")
    check(config.init_model is None or Path(config.init_model).exists(), "init_model",
          f"{config.init_model} does not exist: give a model.pt or a run folder written by scripts/train.py")


def open_run_dir(config: TrainConfig) -> Path:
    """A new run folder, or ``config.resume`` (``aer.rundir.open_run_dir``: only :data:`RESUMABLE_CHANGES`
    may differ from its saved config)."""
    from aer import rundir

    return rundir.open_run_dir(config, RESUMABLE_CHANGES, needs=CHECKPOINT)


def _start_from(trainer: Trainer) -> None:
    """A new run's starting point: ``init_model``'s weights in the online and target networks, and
    ``replay_from``'s transitions in the buffer (with its ``transitions.jsonl`` and counters)."""
    config = trainer.config
    if config.init_model is not None:
        source = load_model(config.init_model)
        check(source.config == config.network, "init_model", f"{config.init_model} has network {source.config}, this run {config.network}")
        trainer.network.load_state_dict(source.state_dict())
        if trainer.target_updater is not None:
            trainer.target_updater.init_()
    if config.replay_from is not None:
        stored, episodes = stored_transitions(Path(config.replay_from))
        for chunk in stored.split(250):
            trainer.buffer.extend(chunk.clone())
        trainer.transitions, trainer.episodes = len(stored), episodes
        shutil.copyfile(Path(config.replay_from) / "transitions.jsonl", trainer.run_dir / "transitions.jsonl")
        log.info("replay buffer filled with the %d transitions of %s", len(stored), config.replay_from)


# --------------------------------------------------------------------------- the two phases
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
                    trainer.log({"offline/" + k.split("/", 1)[1]: v for k, v in validate(trainer).items()}, trainer.updates)
                save_checkpoint(trainer)
    finally:
        bar.close()


def _collect_and_train(trainer: Trainer, stop: _StopFlag, progress: bool) -> None:
    """Collect a transition, extend the buffer, update, evaluate; at episode ends log, then stop or
    checkpoint. The collector is made here: building it resets the env, which must follow the restore."""
    from torchrl.collectors import Collector
    from tqdm import tqdm

    config = trainer.config
    policy = TensorDictSequential(trainer.actor, trainer.exploration)
    rngs = rng_state(trainer)
    collector = Collector(trainer.env, policy, frames_per_batch=1, total_frames=-1)
    set_rngs(trainer, rngs)  # the collector runs the policy once when built: that call draws nothing
    bar = tqdm(total=config.total_transitions, initial=trainer.transitions, desc="transitions", unit="push", disable=not progress)
    episodes_here = 0
    try:
        for batch in collector:
            batch = batch.reshape(-1)[0]
            _extend(trainer, batch)
            for _ in range(config.updates_per_transition if trainer.transitions >= config.learning_starts else 0):
                _update(trainer)
            bar.update(1)
            _evaluate(trainer)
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


# --------------------------------------------------------------------------- the loop's steps
def _extend(trainer: Trainer, batch: TensorDict) -> None:
    """Count one collected transition (``batch``: unbatched, as the collector returns it), advance the
    exploration schedule, store it in the buffer and record it in ``transitions.jsonl``."""
    trainer.transitions += 1
    trainer.exploration.step()
    trainer.episode_return += float(batch["next", "reward"])
    if trainer.episode_start_visibility is None:
        trainer.episode_start_visibility = float(batch["visibility"])
    trainer.buffer.extend(compact(batch[None]))
    _record_transition(trainer, batch)


def _record_transition(trainer: Trainer, batch: TensorDict) -> None:
    """One line of ``transitions.jsonl``: the push, its reward and visibilities, how the push and the grasp
    went (planner failures, suction misses, drops), and the wall time since the previous transition."""
    now = time.perf_counter()
    done = bool(batch["next", "done"])
    state = trainer.env.last_finished if done else trainer.env.state  # after a done step the env has been reset
    with (trainer.run_dir / "transitions.jsonl").open("a") as out:
        out.write(json.dumps({
            "transition": trainer.transitions, "episode": trainer.episodes + 1, "action": int(batch["action"]),
            "reward": round(float(batch["next", "reward"]), 4), "visibility": round(float(batch["visibility"]), 4),
            "next_visibility": round(float(batch["next", "visibility"]), 4), "done": done,
            "push_status": state.last_push.status if state.last_push else None,
            "grasp_status": state.last_grasp.status if state.last_grasp else None,
            "end_reason": state.end_reason if done else "",
            "wall_s": round(now - trainer.last_store_time, 2),  # push, grasp, resets and updates included
        }) + "\n")
    trainer.last_store_time = now


def _update(trainer: Trainer) -> None:
    """One DQN update on a prioritised sample (rotated when augmenting), the target updater's step, the
    sample's new priorities, and a line of ``updates.jsonl`` (loss and sampled indices)."""
    config = trainer.config
    sample = trainer.buffer.sample()
    batch = expand(sample)
    if config.augment_rotations and config.network.directions == "channels":
        batch = rotate_transition(batch, torch.randint(NUM_DIRECTIONS, (batch.shape[0],), generator=trainer.augment_generator))
    transitions = online_transitions(batch)
    loss = trainer.loss(transitions)["loss"]
    trainer.optimizer.zero_grad()
    loss.backward()
    trainer.optimizer.step()
    if trainer.target_updater is not None:
        trainer.target_updater.step()
    sample["td_error"] = transitions["td_error"].reshape(-1, 1)
    trainer.buffer.update_tensordict_priority(sample)
    trainer.updates += 1
    indices = sample["index"].tolist()
    with (trainer.run_dir / "updates.jsonl").open("a") as out:
        out.write(json.dumps({"update": trainer.updates, "transition": trainer.transitions, "loss": loss.item(), "indices": indices}) + "\n")
    trainer.log({"train/loss": loss.item(), "train/epsilon": trainer.exploration.eps}, trainer.transitions)


def _evaluate(trainer: Trainer) -> None:
    """A Q-map image every ``qmap_every`` transitions, a validation round every ``validate_every``."""
    config, n = trainer.config, trainer.transitions
    if config.qmap_every and n % config.qmap_every == 0:
        write_qmap(trainer)
    if config.validate_every and n % config.validate_every == 0:
        trainer.log(validate(trainer), n)


def _end_episode(trainer: Trainer, batch: TensorDict) -> None:
    """Log the episode that ``batch`` (its last transition) ended and reset the episode's sums."""
    state = trainer.env.last_finished  # the collector has already reset the env: env.state is the next episode
    trainer.episodes += 1
    gain = float(batch["next", "visibility"]) - (trainer.episode_start_visibility or 0.0)
    trainer.log({
        "episode/return": trainer.episode_return, "episode/pushes": state.pushes,
        "episode/visibility_gain_per_push": gain / max(state.pushes, 1),
        "episode/grasped": float(state.end_reason == "grasped"), "episode/push_failures": state.push_failures,
        "episode/unplannable_pushes": state.unplannable_pushes,
    }, trainer.transitions)
    log.info("episode %d: %d pushes (%d unplannable), return %.2f, %s", trainer.episodes, state.pushes, state.unplannable_pushes, trainer.episode_return, state.end_reason)
    trainer.episode_return, trainer.episode_start_visibility = 0.0, None


def _should_stop(trainer: Trainer, stop: _StopFlag, episodes_here: int) -> bool:
    """At an episode end: on a signal, at ``total_transitions``, or after ``stop_after_episodes`` here."""
    config = trainer.config
    return (
        stop.requested
        or trainer.transitions >= config.total_transitions
        or (config.stop_after_episodes > 0 and episodes_here >= config.stop_after_episodes)
    )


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
