"""DQN training (aer.learning.train, scripts/train.py): the presets, and real runs of the debug preset.

The training runs are real (the proxy-object clutter task, the planner, TorchRL's collector, buffer and
loss), so every test that starts one is ``slow`` and ``render``; the others are fast.
"""

import json
import math
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from aer.config import ConfigError, dump_config, load_config
from aer.evaluation.curves import episode_grasps, moving_average, plot_offline_curves, plot_training_curves, read_scalar
from aer.geometry import NUM_DIRECTIONS, ROI
from aer.learning.train_config import TrainConfig

ROOT = Path(__file__).resolve().parents[2]


def test_the_dataclass_defaults_are_the_trained_preset():
    assert load_config(TrainConfig, ROOT / "configs/train.yaml") == TrainConfig()


def test_the_refit_preset_is_the_trained_preset_with_offline_updates():
    refit = load_config(TrainConfig, [ROOT / "configs/train.yaml", ROOT / "configs/train_refit.yaml"])
    assert refit == replace(TrainConfig(), name="refit", offline_updates=3000, offline_checkpoint_every=1000)


def test_the_finetune_preset_starts_from_the_shipped_model_with_little_exploration():
    from aer.learning.exploration import ExplorationConfig

    finetune = load_config(TrainConfig, [ROOT / "configs/train.yaml", ROOT / "configs/train_finetune.yaml"])
    assert finetune == replace(TrainConfig(), name="finetune", init_model=Path("results/learned/model.pt"), total_transitions=400,
                               updates_per_transition=1, exploration=ExplorationConfig(eps_start=0.3, anneal_transitions=200))
    assert (ROOT / finetune.init_model).exists()


def test_moving_average_is_the_trailing_mean():
    assert moving_average([1, 2, 3, 4, 5], 2).tolist() == [1.0, 1.5, 2.5, 3.5, 4.5]
    assert moving_average([2, 4], 10).tolist() == [2.0, 3.0]


def test_resume_with_another_config_is_refused_before_training(tmp_path):
    from aer.learning.train import open_run_dir

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    dump_config(load_config(TrainConfig, ROOT / "configs/train_debug.yaml"), run_dir / "config.yaml")
    (run_dir / "checkpoint.pt").write_bytes(b"")
    other = load_config(TrainConfig, ROOT / "configs/train_debug.yaml", overrides={"gamma": 0.9, "resume": str(run_dir)})
    with pytest.raises(ConfigError, match="gamma"):
        open_run_dir(other)


def run_train(*args, timeout=900) -> Path:
    """Run scripts/train.py on the debug preset with ``args``; the run folder it printed."""
    cmd = [sys.executable, "scripts/train.py", "--config", "configs/train_debug.yaml", *args]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return Path(done.stdout.strip().splitlines()[-1].split("run in ")[1].split(" (")[0])


@pytest.fixture(scope="module")
def one_episode_run(tmp_path_factory) -> Path:
    """A debug-preset run stopped after its first episode (asked for 5 transitions): tests copy it before
    they resume or change it."""
    return run_train("--runs-root", str(tmp_path_factory.mktemp("one_episode")), "--total-transitions", "5", "--stop-after-episodes", "1")


def copy_run(run_dir: Path, into: Path) -> Path:
    """A copy of the run folder ``run_dir`` under ``into``, same folder name."""
    return Path(shutil.copytree(run_dir, into / run_dir.name))


def updates(run_dir: Path) -> list[dict]:
    """The run's ``updates.jsonl`` lines."""
    return [json.loads(line) for line in (run_dir / "updates.jsonl").read_text().splitlines()]


@pytest.mark.slow
@pytest.mark.render
def test_resumed_run_repeats_the_uninterrupted_run_exactly(tmp_path, one_episode_run):
    """Train one episode, checkpoint, resume to the end == train to the end in one go: same losses, same
    sampled indices, same transition counts. The uninterrupted run also shows what a run writes."""
    from aer.learning.model_io import load_model

    whole = run_train("--runs-root", str(tmp_path / "whole"), "--total-transitions", "5")
    for name in ("checkpoint.pt", "model.pt", "config.yaml", "updates.jsonl"):
        assert (whole / name).is_file(), name
    assert list((whole / "qmaps").glob("*.png")) and list((whole / "metrics").rglob("*loss*"))
    log = updates(whole)
    assert log and all(math.isfinite(u["loss"]) and len(u["indices"]) == 2 for u in log)
    net = load_model(whole)
    assert net(torch.zeros(1, ROI, ROI), torch.zeros(1, ROI, ROI)).shape == (NUM_DIRECTIONS * ROI * ROI,)
    steps, losses = read_scalar(whole, "train/loss")
    assert [u["loss"] for u in log] == pytest.approx(losses.tolist()) and steps.tolist() == [u["transition"] for u in log]
    pushes = [json.loads(line) for line in (whole / "transitions.jsonl").read_text().splitlines()]
    assert all(t["push_status"] and (t["end_reason"] != "") == t["done"] for t in pushes)  # world failures are logged per push
    _, logged_grasps = read_scalar(whole, "episode/grasped")
    assert len(logged_grasps) >= 1 and logged_grasps.tolist() == episode_grasps(whole)[1].tolist()  # the episode that ended, not the next
    plot_training_curves(whole, tmp_path / "curve.png")
    assert (tmp_path / "curve.png").stat().st_size > 10_000

    part = copy_run(one_episode_run, tmp_path / "part")
    first = len(updates(part))
    resumed = run_train("--resume", str(part), "--total-transitions", "5")
    assert resumed == part
    assert 1 <= first < len(log)  # the resume did part of the work
    checkpoints = [line for line in (part / "log.txt").read_text().splitlines() if "checkpoint at" in line]
    # the resumed part logs into the run's log; a run ends with an episode, so it may pass the 5 it was asked for
    assert checkpoints[-1].endswith(f"checkpoint at {len(pushes)} transitions, {len(log)} updates")
    assert updates(part) == log
    assert read_scalar(part, "train/loss")[1].tolist() == pytest.approx([u["loss"] for u in log])  # CSV metrics redone, not doubled


@pytest.mark.slow
@pytest.mark.render
def test_offline_refit_learns_from_a_finished_run_and_resumes_exactly(tmp_path, one_episode_run):
    """A run started from another run's model and replay makes updates on those transitions without
    collecting; stopped after 2 of its 4 offline updates and resumed, it repeats the uninterrupted run."""
    from aer.learning.checkpoint import stored_transitions

    source = copy_run(one_episode_run, tmp_path / "source")
    stored, episodes = stored_transitions(source)
    source_lines = (source / "transitions.jsonl").read_text()
    assert len(stored) == len(source_lines.splitlines()) >= 1 and episodes == 1
    refit = ("--replay-from", str(source), "--init-model", str(source / "model.pt"), "--total-transitions", "1",
             "--offline-checkpoint-every", "2", "--validate-every", "0")
    whole = run_train("--runs-root", str(tmp_path / "whole"), *refit, "--offline-updates", "4")
    log = updates(whole)
    assert [u["update"] for u in log] == [1, 2, 3, 4] and all(u["transition"] == len(stored) for u in log)  # no collection
    assert (whole / "transitions.jsonl").read_text() == source_lines
    checkpoints = [line.split("INFO aer.learning.checkpoint: ")[1] for line in (whole / "log.txt").read_text().splitlines() if "checkpoint at" in line]
    assert checkpoints == [f"checkpoint at {len(stored)} transitions, {n} updates" for n in (2, 4)]  # none written twice
    assert all(0 <= i < len(stored) for u in log for i in u["indices"])
    source_weights, refit_weights = torch.load(source / "model.pt")["state_dict"], torch.load(whole / "model.pt")["state_dict"]
    assert any(not torch.equal(source_weights[k], refit_weights[k]) for k in source_weights)  # it learned

    plot_offline_curves(whole, tmp_path / "offline.png")
    assert (tmp_path / "offline.png").stat().st_size > 10_000

    part = run_train("--runs-root", str(tmp_path / "part"), *refit, "--offline-updates", "2")
    assert updates(part) == log[:2]
    run_train("--resume", str(part), *refit, "--offline-updates", "4")
    assert updates(part) == log


@pytest.mark.slow
@pytest.mark.render
def test_sigterm_finishes_the_episode_writes_a_checkpoint_and_exits_cleanly(tmp_path):
    import os
    import signal
    import time

    cmd = [sys.executable, "scripts/train.py", "--config", "configs/train_debug.yaml", "--runs-root", str(tmp_path),
           "--total-transitions", "1000"]
    run = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    deadline = time.time() + 600
    while time.time() < deadline and not list(tmp_path.glob("*/transitions.jsonl")):
        time.sleep(0.5)
    run.send_signal(signal.SIGTERM)
    out, _ = run.communicate(timeout=600)
    assert run.returncode == 0
    run_dir = next(tmp_path.glob("train_debug__*"))
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    transitions = [json.loads(line) for line in (run_dir / "transitions.jsonl").read_text().splitlines()]
    assert state["counters"]["transitions"] == len(transitions) < 1000 and transitions[-1]["done"]
    assert not list(run_dir.glob("*.tmp")) and os.path.isdir(run_dir / state["buffer"])
    assert sorted(p.name for p in run_dir.glob("buffer-*")) == [state["buffer"]]  # the previous buffer folder is gone


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("cut", ["while_writing", "at_the_rename"])
def test_a_checkpoint_cut_off_while_written_leaves_the_previous_one_whole(tmp_path, monkeypatch, cut, one_episode_run):
    """A checkpoint whose writing stops (disk full, kill) before its rename leaves the previous checkpoint
    and the buffer folder it names as they were, and the run resumes from them."""
    from aer.learning.checkpoint import CHECKPOINT, load_checkpoint, save_checkpoint
    from aer.learning.trainer import build

    run_dir = copy_run(one_episode_run, tmp_path)
    good = torch.load(run_dir / CHECKPOINT, weights_only=False)
    trainer = build(replace(load_config(TrainConfig, run_dir / "config.yaml"), resume=run_dir), run_dir)
    try:
        load_checkpoint(trainer, run_dir / CHECKPOINT)
        stored = len(trainer.buffer)
        trainer.buffer.extend(trainer.buffer.storage[:2].clone())
        trainer.transitions += 2
        real_save, real_replace = torch.save, Path.replace

        def half_written(obj, path, *args, **kwargs):
            Path(path).write_bytes(b"\x80\x02half")
            raise OSError("No space left on device")

        def failing_rename(self, target):
            if Path(target).name == CHECKPOINT:
                raise OSError("killed")
            return real_replace(self, target)

        if cut == "while_writing":
            monkeypatch.setattr(torch, "save", half_written)
        else:
            monkeypatch.setattr(Path, "replace", failing_rename)
        with pytest.raises(OSError):
            save_checkpoint(trainer)
        monkeypatch.setattr(torch, "save", real_save)
        monkeypatch.setattr(Path, "replace", real_replace)

    finally:
        trainer.env.close()
    kept = torch.load(run_dir / CHECKPOINT, weights_only=False)
    assert kept["counters"] == good["counters"] and kept["buffer"] == good["buffer"]
    resumed = build(replace(load_config(TrainConfig, run_dir / "config.yaml"), resume=run_dir), run_dir)
    try:
        load_checkpoint(resumed, run_dir / CHECKPOINT)
        assert resumed.transitions == good["counters"]["transitions"] and len(resumed.buffer) == stored
    finally:
        resumed.env.close()
