"""The whole training state on disk, so a resumed run continues exactly where it stopped.

A checkpoint is ``checkpoint.pt`` (model, target, optimizer, exploration schedule, RNGs, counters, the
env's scene cursor, the metric files' line counts) plus the buffer folder it names (``buffer-a`` or
``buffer-b``: the buffer's sampler, writer and stored count; the transitions stay in ``buffer_storage/``,
:func:`aer.learning.replay.in_place_checkpointer`). The buffer goes to the folder not in use, then
``checkpoint.pt`` is renamed over the old one: a checkpoint cut off while written never replaces a good
one. Loading truncates ``updates.jsonl``, ``transitions.jsonl`` and the CSV metrics to the checkpoint's
lines, so what the resumed run redoes is not logged twice.
"""

from __future__ import annotations

import logging
import random
import shutil
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from aer.learning.model_io import save_model
from aer.learning.replay import stored_length
from aer.learning.trainer import Trainer

log = logging.getLogger(__name__)
CHECKPOINT = "checkpoint.pt"
BUFFER_FOLDERS = ("buffer-a", "buffer-b")
"""The two buffer folders a run alternates between (the one in use is never overwritten)."""
UNNAMED_BUFFER = "buffer"
"""The buffer folder of a checkpoint that names none (``buffer.tmp``, ``buffer.old``: its temporary ones)."""


def save_checkpoint(trainer: Trainer) -> Path:
    """Write the whole training state to ``checkpoint.pt`` and the buffer to a folder it names, so a kill
    while writing leaves the previous pair intact (:func:`_commit_checkpoint`). Also writes ``model.pt``."""
    run_dir = trainer.run_dir
    buffer_name = BUFFER_FOLDERS[1] if trainer.buffer_dir == BUFFER_FOLDERS[0] else BUFFER_FOLDERS[0]
    shutil.rmtree(run_dir / buffer_name, ignore_errors=True)
    trainer.buffer.dumps(run_dir / buffer_name)
    state = {
        "model": trainer.actor.state_dict(),
        "loss": trainer.loss.state_dict(),
        "optimizer": trainer.optimizer.state_dict(),
        **rng_state(trainer),
        "target_updater_counter": None if trainer.target_updater is None else trainer.target_updater.counter,
        "env": trainer.env.scene_cursor(),
        "counters": {"transitions": trainer.transitions, "updates": trainer.updates, "episodes": trainer.episodes},
        "metric_lines": {str(p.relative_to(run_dir)): _line_count(p) for p in _metric_files(run_dir)},
        "buffer": buffer_name,
    }
    _commit_checkpoint(state, run_dir)
    trainer.buffer_dir = buffer_name
    trainer.checkpointed = (trainer.transitions, trainer.updates)
    save_model(trainer.network, trainer.config.network, run_dir / "model.pt")
    log.info("checkpoint at %d transitions, %d updates", trainer.transitions, trainer.updates)
    return run_dir / CHECKPOINT


def _commit_checkpoint(state: dict, run_dir: Path) -> None:
    """Write ``state`` beside ``checkpoint.pt`` and rename it over it: the rename is the one moment the new
    checkpoint (and the buffer folder it names) replaces the old one. Then drop every buffer folder it does
    not name (never the replay storage itself, ``buffer_storage``)."""
    tmp = run_dir / (CHECKPOINT + ".tmp")
    torch.save(state, tmp)
    tmp.replace(run_dir / CHECKPOINT)
    unnamed = {UNNAMED_BUFFER, UNNAMED_BUFFER + ".tmp", UNNAMED_BUFFER + ".old"}
    for name in (set(BUFFER_FOLDERS) | unnamed) - {state["buffer"]}:
        shutil.rmtree(run_dir / name, ignore_errors=True)


def load_checkpoint(trainer: Trainer, path: Path) -> None:
    """Restore the whole training state from ``path`` into a freshly built ``trainer``."""
    state = torch.load(path, weights_only=False)
    trainer.actor.load_state_dict(state["model"])
    trainer.loss.load_state_dict(state["loss"])
    trainer.optimizer.load_state_dict(state["optimizer"])
    if trainer.target_updater is not None:
        trainer.target_updater.counter = state["target_updater_counter"]
    set_rngs(trainer, state)
    trainer.env.set_scene_cursor(state["env"])
    counters = state["counters"]
    trainer.transitions, trainer.updates, trainer.episodes = counters["transitions"], counters["updates"], counters["episodes"]
    trainer.checkpointed = (trainer.transitions, trainer.updates)
    trainer.buffer_dir = state.get("buffer", UNNAMED_BUFFER)
    trainer.buffer.loads(path.parent / trainer.buffer_dir)
    _truncate_lines(path.parent / "updates.jsonl", trainer.updates)
    _truncate_lines(path.parent / "transitions.jsonl", trainer.transitions)
    for name, lines in state.get("metric_lines", {}).items():  # the CSV metrics logged after the checkpoint are redone too
        _truncate_lines(path.parent / name, lines)


def stored_transitions(run_dir: Path) -> tuple[TensorDict, int]:
    """The transitions a run's ``checkpoint.pt`` holds (memory-mapped, stored form:
    :func:`aer.learning.replay.compact`) and its episode count. The storage is either the checkpoint's
    copy or, from an in-place checkpoint, the run's ``buffer_storage/``."""
    state = torch.load(run_dir / CHECKPOINT, weights_only=False, map_location="cpu")
    storage_dir = run_dir / state.get("buffer", UNNAMED_BUFFER) / "storage"
    length, in_place = stored_length(storage_dir)
    return TensorDict.load_memmap(run_dir / "buffer_storage" if in_place else storage_dir)[:length], state["counters"]["episodes"]


def rng_state(trainer: Trainer) -> dict:
    """The exploration schedule and every random generator but the buffer's (the buffer saves its own)."""
    return {
        "exploration": {"steps": int(trainer.exploration.steps), "generator": trainer.exploration.generator.get_state()},
        "augment_generator": trainer.augment_generator.get_state(),
        "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()},
    }


def set_rngs(trainer: Trainer, state: dict) -> None:
    """Inverse of :func:`rng_state` (``state`` may be a whole checkpoint)."""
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
    """Keep the first ``keep`` lines of ``path``: what was logged after the checkpoint is redone."""
    if path.is_file():
        lines = path.read_text().splitlines(keepends=True)[:keep]
        path.write_text("".join(lines))
