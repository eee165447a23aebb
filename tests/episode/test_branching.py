"""Branching from a saved state: a push replayed from a decision point is the same in two fresh processes,
the fresh-PhysX restore reproduces it inside one process (after another push ran in between), and it
gives the same outcome as rebuilding the scene and restoring the state."""

import json
import subprocess
import sys

import pytest

from aer.config import ConfigError
from aer.episode.branching import BranchingConfig
from aer.preflight import REPO_ROOT

SEED = 11
"""A proxy pile of 6 objects whose start needs a push (the first seed from 11 that does)."""


def test_an_unknown_restore_method_is_refused():
    with pytest.raises(ConfigError, match="restore"):
        BranchingConfig(restore="teleport")
    with pytest.raises(ConfigError, match="free_motion"):
        BranchingConfig(free_motion="skipped")


@pytest.mark.render
@pytest.mark.slow
def test_a_push_from_a_saved_state_is_the_same_in_two_fresh_processes_and_after_a_restore():
    command = [sys.executable, "-m", "aer.episode.branching", "--seed", str(SEED), "--actions", "3"]
    runs = [subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = []
    for run in runs:
        stdout, stderr = run.communicate(timeout=600)
        assert run.returncode == 0, stderr[-2000:]
        outputs.append(json.loads(stdout.strip().splitlines()[-1]))
    first, second = outputs
    assert first == second  # bit-identical: statuses, visibilities, robot time, every object's pose
    *drawn, again = first
    pushed = next(o for o in drawn if o["status"] == "ok")
    assert pushed["moved"], "the replayed push should move something"
    assert drawn.index(pushed) < len(drawn) - 1, "another push should run between the push and its repeat"
    assert again == pushed  # the fresh-PhysX restore undid the pushes after it exactly


@pytest.mark.render
@pytest.mark.slow
def test_the_fresh_physx_restore_gives_the_rebuild_and_restore_outcome():
    import numpy as np

    from aer.episode.branching import Brancher, valid_actions
    from aer.episode.config import EpisodeConfig
    from aer.episode.env import AEReorientEnv
    from aer_tasks.clutter import ClutterConfig

    config = EpisodeConfig(task=ClutterConfig(num_objects=6, asset_set="proxy"), skip_solved_scenes=True)
    env = AEReorientEnv(config, seed=SEED)
    try:
        env.reset()
        brancher = Brancher(env.task, config, perceiver=env.perceiver)
        point = brancher.save(planner_seed=SEED)
        [action] = valid_actions(point, 1, np.random.default_rng(SEED))
        rebuilt = Brancher(env.task, config, BranchingConfig(restore="rebuild"), env.perceiver).try_push(point, action)
        fresh = brancher.try_push(point, action)
        assert fresh.summary() == rebuilt.summary()
        assert fresh.restore_wall_s < rebuilt.restore_wall_s
        brancher.restore(point)
        again = brancher.save(planner_seed=SEED)  # the restored scene looks as the saved one did
        assert again.target_id == point.target_id and again.visibility == point.visibility
        assert np.array_equal(again.perception.maps.height, point.perception.maps.height)
    finally:
        env.close()
