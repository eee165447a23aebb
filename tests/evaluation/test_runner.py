"""Evaluation records: every method on short proxy episodes, and a resume after SIGKILL."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from aer.episode.config import EpisodeConfig
from aer.evaluation.runner import MACHINE_FIELDS, EvalConfig, evaluate, finished_episodes
from aer_tasks.clutter import ClutterConfig

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.render, pytest.mark.slow]
FIELDS = {
    "episode", "seed", "scenes", "num_objects", "target_model", "method", "success", "grasp_success", "visibility_start", "visibility_final_grasp", "pushes",
    "max_pushes", "push_failures", "ineffective_pushes", "push_gains", "unplannable_pushes", "max_unplannable_pushes", "unplannable_radius_m", "sim_time_s", "planning_time_s", "end_reason", "grasp_status", "place_status", "pose_appearance", "goal_distance_m", "goal_angle_deg", "failure_reason", "commit", "cpu",
}


def short_episode(num_objects: int = 4, max_pushes: int = 1) -> EpisodeConfig:
    """A short evaluation episode on a small proxy pile."""
    return EpisodeConfig(task=ClutterConfig(num_objects=num_objects, asset_set="proxy"), max_pushes=max_pushes, estimate_grasp_pose=True)


SHORT = dict(scenes="random", episodes=2, episode=short_episode(), intermediate_release=False, workers=2)


LOOKAHEAD_FIELDS = {"privileged", "lookahead_decisions", "lookahead_branches", "lookahead_wall_s", "lookahead_wall_s_per_decision", "lookahead_sim_time_s"}


@pytest.mark.parametrize("method", ["none", "random", "heuristic", "learned", "lookahead"])
def test_two_short_episodes_write_complete_records(tmp_path, method):
    from aer.learning.fcn import FCNConfig, PushFCN
    from aer.learning.model_io import save_model

    network = FCNConfig(width=8, groups=4)
    save_model(PushFCN(network), network, tmp_path / "model.pt")  # untrained: the wiring is under test
    path = evaluate(EvalConfig(method=method, out_dir=tmp_path, model=tmp_path / "model.pt", **SHORT), progress=False)
    records = [json.loads(line) for line in path.read_text().splitlines()]
    assert sorted(r["episode"] for r in records) == [0, 1]
    for record in records:
        extra = {"model"} if method == "learned" else (LOOKAHEAD_FIELDS if method == "lookahead" else set())
        assert set(record) == FIELDS | extra and record["method"] == method
        assert record["scenes"] == "random" and record["num_objects"] == 4
        assert 0.0 <= record["visibility_start"] <= 1.0 and 0 <= record["pushes"] <= 1
        assert record["success"] == (record["failure_reason"] == "")
        if method == "none":
            assert record["pushes"] == 0
        if method == "lookahead":  # the candidates' cost, per decision it made
            assert record["privileged"] and record["lookahead_branches"] <= 8 * record["lookahead_decisions"]
            assert record["lookahead_decisions"] >= record["pushes"] and record["lookahead_wall_s"] >= 0


def test_killed_evaluation_resumes_without_duplicates_or_gaps(tmp_path):
    """A second driver on the running evaluation's output is refused, naming the first; the first, killed
    after one episode, leaves no lock held, and its rerun completes the records, each episode once."""
    from aer.config import ConfigError

    args = [sys.executable, "scripts/evaluate.py", "--method", "none", "--scenes", "random", "--episodes", "2",
            "--episode.task.num-objects", "4", "--episode.task.asset-set", "proxy", "--no-intermediate-release", "--workers", "1", "--out-dir", str(tmp_path)]
    path = tmp_path / "none__random-4obj.jsonl"
    run = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 240
    lock = tmp_path / "none__random-4obj.jsonl.lock"
    while time.time() < deadline and not (lock.is_file() and lock.read_text()):
        time.sleep(0.2)
    second = EvalConfig(method="none", out_dir=tmp_path, **{**SHORT, "workers": 1})
    with pytest.raises(ConfigError, match=rf'is being written by .*"pid": {run.pid}'):  # one driver per output
        evaluate(second, progress=False)
    while time.time() < deadline and len(finished_episodes(path)) < 1:
        time.sleep(0.5)
    os.killpg(run.pid, signal.SIGKILL)
    run.wait()
    first = finished_episodes(path)
    assert len(first) == 1
    # the killed driver's writer lock died with it: the rerun is not refused
    subprocess.run(args, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=400)
    episodes = [json.loads(line)["episode"] for line in path.read_text().splitlines()]
    assert sorted(episodes) == [0, 1]


def test_an_episode_that_overruns_is_recorded_as_an_error_and_the_run_goes_on(tmp_path):
    config = EvalConfig(method="none", out_dir=tmp_path, episode_timeout_s=1.0, **SHORT)
    path = evaluate(config, progress=False)
    records = [json.loads(line) for line in path.read_text().splitlines()]
    assert sorted(r["episode"] for r in records) == [0, 1]
    assert all(not r["success"] and r["error"].startswith("timeout") for r in records)
    assert "timeout" in (tmp_path / "errors.log").read_text()


def test_the_same_seed_gives_the_same_record_in_fresh_processes(tmp_path):
    """Each episode runs in a fresh worker process, so a rerun of a seed repeats its record (wall times aside).
    Pushes come first whatever the start visibility (``explore_below_visibility`` 1.0), so that the record
    covers pushes on every machine: seed 3's target started 99 % visible and was grasped unpushed on one
    machine here, while CI's run of the same commit pushed."""
    episode = replace(short_episode(num_objects=8, max_pushes=2), explore_below_visibility=1.0)
    config = dict(SHORT, episodes=1, workers=1, episode=episode, first_seed=3)
    records = []
    for run in ("first", "again"):
        path = evaluate(EvalConfig(method="random", out_dir=tmp_path / run, **config), progress=False)
        [record] = [json.loads(line) for line in path.read_text().splitlines()]
        record.pop("planning_time_s")  # wall time
        records.append(record)
    assert records[0] == records[1]
    assert records[0]["pushes"] >= 1 and records[0]["sim_time_s"] > 0, records[0]  # pushes, RNG and planner included


def test_a_failed_grasp_keeps_its_status_and_reason_in_the_failure_reason():
    from aer.evaluation.runner import _grasp_failure
    from aer.skills.grasp import GraspOutcome

    unreachable = GraspOutcome("no_plan", "no candidate passed IK", None, None, 4, 0.0, 0.3)  # validation pile 300530: the pitcher 0.86 m from the base
    assert _grasp_failure("visible_but_grasp_failed", unreachable) == "visible_but_grasp_failed: no_plan: no candidate passed IK"
    assert _grasp_failure("", unreachable) == "no_plan: no candidate passed IK"
    assert _grasp_failure("push_budget_spent", None) == "push_budget_spent" and _grasp_failure("", None) == "no_grasp"


BEHAVIOUR_CHECK = ROOT / "tests" / "data" / "behaviour_check"


def test_a_record_of_the_behaviour_check_replays_field_for_field(tmp_path):
    """The random-push episode on occluded validation pile 310000 as main recorded it before issue 36's
    restructuring (tests/data/behaviour_check/README.md): the same record today, wall-clock fields aside."""
    import shutil

    (expected,) = [r for r in map(json.loads, (BEHAVIOUR_CHECK / "random__check_scenes.jsonl").read_text().splitlines())
                   if Path(r["scene_file"]).name == "occluded_val_00_seed310000.json"]
    scenes = tmp_path / "check_scenes"
    scenes.mkdir()
    shutil.copy(ROOT / "tasks" / "scenes" / "occluded_val" / "occluded_val_00_seed310000.json", scenes)
    path = evaluate(EvalConfig(method="random", scenes=str(scenes), out_dir=tmp_path), progress=False)
    (record,) = map(json.loads, path.read_text().splitlines())
    assert Path(record.pop("scene_file")).name == Path(expected.pop("scene_file")).name
    # fields added to the records since (the pushes' gains, the ineffective pushes) aside
    assert {k: record[k] for k in expected if k not in MACHINE_FIELDS} == {k: v for k, v in expected.items() if k not in MACHINE_FIELDS}
    assert record["pushes"] == 1 and record["success"]  # a push, a grasp and a place: the whole chain is under test
    assert record["ineffective_pushes"] == 0 and len(record["push_gains"]) == 1
