"""The lookahead (privileged): the push it executes is the branch it chose, and it picks the best of its
candidates by the paper's push reward."""

import numpy as np
import pytest
import torch

from aer.config import ConfigError
from aer.episode.lookahead import LookaheadConfig


def test_a_lookahead_needs_a_candidate():
    with pytest.raises(ConfigError, match="candidates"):
        LookaheadConfig(candidates=0)


@pytest.mark.render
@pytest.mark.slow
def test_the_executed_push_is_the_best_candidate_and_does_what_its_branch_did():
    from aer.episode.branching import object_poses
    from aer.episode.config import EpisodeConfig
    from aer.episode.env import AEReorientEnv
    from aer.episode.lookahead import Lookahead, score
    from aer_tasks.clutter import ClutterConfig

    config = EpisodeConfig(task=ClutterConfig(num_objects=6, asset_set="proxy", target_visibility_range=(0.01, 0.9)))
    env = AEReorientEnv(config, seed=11)
    try:
        td = env.reset()
        policy = Lookahead(env, LookaheadConfig(candidates=4), np.random.default_rng(0))
        chosen = []
        original = policy.brancher.branch
        policy.brancher.branch = lambda point, actions: chosen.extend(original(point, actions)) or chosen
        action = policy(td["action_mask"].numpy())
        best = max(chosen, key=lambda o: score(o, config.change_cells))
        assert action == best.action and len(chosen) == 4 and policy.cost.decisions == 1 and policy.cost.branches == 4
        assert all(score(best, config.change_cells) >= score(o, config.change_cells) for o in chosen)
        td["action"] = torch.tensor(action)
        seen = []  # the env's view after the push, before the grasp attempt that follows
        env.on_pushed = lambda: seen.append((object_poses(env.task), env.state.visibility))
        env.step(td)
        (poses, visibility), = seen
        assert env.state.last_push.moved == best.push.moved and env.state.last_push.sim_time_s == best.push.sim_time_s
        assert np.array_equal(poses, best.object_poses)  # exact: the env restores and seeds as the branch did
        # the env counts visible pixels with the visibility camera's tiles, the branch with the RGB-D camera: a pixel or two apart on some CPUs
        assert visibility == pytest.approx(best.visibility_after, abs=2.0 / best.after.alone[best.target_index])
    finally:
        env.close()
