"""Bad input refused before the first episode, naming the file (aer.evaluation.errors.check_inputs, called
by evaluate), and the cause a dead worker leaves in its episode's record (aer.jobs.worker_cause)."""

import json
import shutil
import subprocess
import sys
from dataclasses import replace

import pytest

from aer import jobs
from aer.config import ConfigError
from aer.evaluation import runner
from aer.evaluation.runner import EvalConfig, evaluate
from aer.jobs import worker_cause
from aer.preflight import REPO_ROOT
from aer_tasks.clutter import ClutterConfig
from aer_tasks.scene_sets import challenging_scene_paths


@pytest.fixture
def no_episode(monkeypatch):
    """Fail the test if an episode's worker would start."""
    def started(module, job, *args, **kwargs):
        raise AssertionError(f"job {job} started")

    monkeypatch.setattr(jobs, "run_process", started)


def refused(config: EvalConfig, match: str) -> None:
    """``evaluate(config)`` raises ConfigError matching ``match`` before any episode and writes no record file."""
    with pytest.raises(ConfigError, match=match):
        evaluate(config, progress=False)
    assert not config.jsonl_path.exists()


@pytest.mark.render
def test_the_demo_refuses_a_broken_scene_file_or_model_before_making_its_run_folder(tmp_path):
    from aer.evaluation.demo import DemoConfig, run_demo

    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    corrupt = tmp_path / "model.pt"
    corrupt.write_bytes(b"\x02 not a torch file")
    with pytest.raises(ConfigError, match="broken.json is not readable JSON"):
        run_demo(DemoConfig(method="heuristic", scene_file=broken, runs_root=tmp_path / "runs"))
    with pytest.raises(ConfigError, match="model file .*model.pt cannot be loaded"):
        run_demo(DemoConfig(model=corrupt, seed=0, runs_root=tmp_path / "runs", episode=replace(DemoConfig().episode, task=ClutterConfig(asset_set="proxy"))))
    assert not (tmp_path / "runs").exists()


def test_a_scene_folder_holding_a_broken_json_file_is_refused(tmp_path, no_episode):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    shutil.copy(challenging_scene_paths()[0], scenes / "a_good.json")
    (scenes / "b_broken.json").write_text('{"format": "ae-reorient-scene", "version": 1,')
    refused(EvalConfig(scenes=str(scenes), out_dir=tmp_path / "eval"), r"b_broken\.json is not readable JSON")


def test_a_scene_file_with_a_bad_field_is_refused_naming_the_field(tmp_path, no_episode):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    scene = json.loads(challenging_scene_paths()[0].read_text())
    (scenes / "bad.json").write_text(json.dumps({**scene, "target_index": 99}))
    refused(EvalConfig(scenes=str(scenes), out_dir=tmp_path / "eval"), r"bad\.json: 'target_index' must be an index")


def test_a_corrupt_model_file_is_refused(tmp_path, no_episode):
    model = tmp_path / "model.pt"
    model.write_bytes(b"not a model, e.g. a download cut short")
    refused(EvalConfig(method="learned", model=model, episodes=3, out_dir=tmp_path / "eval"), rf"model file {model} cannot be loaded")


def test_an_empty_scene_folder_is_refused(tmp_path, no_episode):
    scenes = tmp_path / "empty_scenes"
    scenes.mkdir()
    refused(EvalConfig(scenes=str(scenes), out_dir=tmp_path / "eval"), r"empty_scenes holds no scene file")


TRACEBACK = """\
/venv/lib/python3.11/site-packages/torch/__init__.py:1: UserWarning: something harmless
  warnings.warn(
Traceback (most recent call last):
  File "<frozen runpy>", line 198, in _run_module_as_main
  File "/work/main/aer/evaluation/runner.py", line 320, in <module>
    record = run_episode(from_dict(EvalConfig, job["config"], source="evaluation job"), job["spec"])
aer_tasks.scene_file.SceneFileError: scene file s/broken.json is not readable JSON: Expecting value: line 1 column 2 (char 1)
"""

SEGFAULT = """\
Fatal Python error: Segmentation fault

Thread 0x00007f0000000000 (most recent call first):
  File "/venv/lib/python3.11/site-packages/mplib/planner.py", line 400 in plan_pose
Extension modules: numpy.core._multiarray_umath, torch._C (total: 2)
"""


@pytest.mark.parametrize(("stderr", "cause"), [
    (TRACEBACK, "aer_tasks.scene_file.SceneFileError: scene file s/broken.json is not readable JSON: Expecting value: line 1 column 2 (char 1)"),
    (TRACEBACK + "Exception ignored in atexit callback: <function shutdown>\n", TRACEBACK.splitlines()[-1]),  # the exception, not the noise after it
    (SEGFAULT, "Fatal Python error: Segmentation fault"),
    ("Killed\n\n", "Killed"),  # no exception line: the last line there is
    ("", ""),
])
def test_the_cause_of_a_worker_death_is_its_last_error_line(stderr, cause):
    assert worker_cause(stderr) == cause


def test_a_cause_is_cut_to_a_record_sized_line():
    assert len(worker_cause("ValueError: " + "x" * 5000)) == 300


@pytest.mark.slow
def test_a_worker_that_dies_records_its_exception(tmp_path):
    """A real worker process (about 15 s of imports) that fails on its job: its record names the exception."""
    model = tmp_path / "model.pt"
    model.write_bytes(b"")
    config = EvalConfig(method="learned", model=model, out_dir=tmp_path)
    model.unlink()  # the worker's own check of its config now fails
    runner._run_pending(config, [{"episode": 0, "seed": 0}], tmp_path / "records.jsonl", progress=False)
    (record,) = [json.loads(line) for line in (tmp_path / "records.jsonl").read_text().splitlines()]
    assert record["error"].startswith("worker process failed (exit code 1): aer_tasks.config_checks.ConfigError: evaluation job")
    assert f"no model file {model}" in record["error"] and record["failure_reason"] == "error: " + record["error"]
    assert "Traceback" in (tmp_path / "errors.log").read_text()


@pytest.mark.slow
@pytest.mark.render
def test_the_script_stops_on_a_broken_scene_file_with_a_message_naming_it(tmp_path):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (scenes / "broken.json").write_text("{")
    done = subprocess.run([sys.executable, "scripts/evaluate.py", "--scenes", str(scenes), "--out-dir", str(tmp_path / "eval")],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and f"error: scene file {scenes / 'broken.json'} is not readable JSON" in done.stderr, done.stderr[-2000:]
    assert "Traceback" not in done.stderr and not (tmp_path / "eval").exists()
