"""The distributed collection path: TorchRL's RayCollector on a local Ray cluster, driving the real env
(proxy objects) in a remote worker process, as a multi-machine run would (README: Scaling out)."""

import functools

import pytest
import torch

from aer.benchmark.stages import RandomValidPush
from aer.episode.config import EpisodeConfig
from aer.episode.env import AEReorientEnv
from aer.episode.reward import CHANGE_BONUS, GRASP_BONUS, visibility_reward
from aer_tasks.clutter import ClutterConfig

pytestmark = [pytest.mark.render, pytest.mark.slow]


def test_ray_collector_on_a_local_cluster_returns_valid_push_transitions():
    from torchrl.collectors.distributed import RayCollector

    task = ClutterConfig(num_objects=4, asset_set="proxy", target_visibility_range=(0.01, 0.9))
    episode = EpisodeConfig(task=task, max_pushes=2, skip_solved_scenes=True)
    # address 'local': a Ray instance of its own, not a cluster another test has started on this machine
    collector = RayCollector(
        [functools.partial(AEReorientEnv, episode, seed=123)], RandomValidPush(seed=0), frames_per_batch=1, total_frames=3,
        ray_init_config={"address": "local", "num_cpus": 2, "include_dashboard": False}, remote_configs={"num_cpus": 1},
    )
    batches = []
    try:
        for batch in collector:  # (list() would ask the collector for a len() it does not have)
            batches.append(batch)
    finally:
        collector.shutdown()
    assert sum(b.numel() for b in batches) == 3
    paper_rewards = {round(visibility_reward(dv) + change + grasp, 4)
                     for dv in (-1.0, 0.0, 0.05, 0.2, 0.5) for change in (0.0, CHANGE_BONUS) for grasp in (0.0, GRASP_BONUS)}
    for batch in batches:
        step = batch.reshape(-1)[0]
        assert bool(step["action_mask"][step["action"]])  # the push taken was valid where it was taken
        assert round(float(step["next", "reward"]), 4) in paper_rewards
        assert step["next", "height"].shape == torch.Size([1, 224, 224])
