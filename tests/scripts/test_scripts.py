"""Smoke runs of the entry points with tiny budgets, in fresh processes (as a user runs them)."""

import json
import subprocess
import sys

import pytest

from aer.preflight import REPO_ROOT

pytestmark = [pytest.mark.render, pytest.mark.slow]


def run(*args, timeout=300):
    out = subprocess.run([sys.executable, *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stderr[-3000:]
    return out


def test_demo_runs_the_learned_policy_and_writes_a_video_frames_and_the_record(tmp_path):
    from aer.learning.fcn import FCNConfig, PushFCN
    from aer.learning.model_io import save_model

    model = tmp_path / "model.pt"
    save_model(PushFCN(FCNConfig(width=8, groups=4)), FCNConfig(width=8, groups=4), model)
    runs = tmp_path / "runs"
    run("scripts/demo.py", "--seed", "0", "--episode.task.asset-set", "proxy", "--episode.task.num-objects", "5", "--episode.max-pushes", "1", "--video-every", "20",
        "--model", str(model), "--runs-root", str(runs))
    (run_dir,) = runs.iterdir()
    for name in ("episode.mp4", "frames.png", "summary.json", "config.yaml", "log.txt"):
        assert (run_dir / name).stat().st_size > 0, name
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["method"] == "learned" and summary["model"] == str(model) and summary["num_objects"] == 5
    assert isinstance(summary["success"], bool) and summary["pushes"] <= 1 and summary["end_reason"]
    assert (run_dir / "pushes.png").exists() == (summary["pushes"] > 0)  # the view before the push, the push drawn, and after it


def test_make_scenes_writes_loadable_scene_files(tmp_path):
    from aer_tasks.scene_file import load_scene

    run("scripts/make_scenes.py", "--count", "1", "--asset-set", "proxy", "--num-objects", "6",
        "--visibility-low", "0.01", "--visibility-high", "1.0", "--out-dir", str(tmp_path), "--prefix", "t")
    (path,) = tmp_path.glob("t_00_seed*.json")
    spec = load_scene(path)
    assert len(spec.model_ids) == 6 and 0.01 <= spec.target_visibility <= 1.0
