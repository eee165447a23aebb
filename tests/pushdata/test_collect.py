"""The data engine on the real simulator (proxy piles): a branch is the env's own push, relabelling
gives the env's reward for the episode's target, a collected pile regenerates the observations it was
labelled from, and its examples load as the env's TensorDicts."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from aer.episode.config import EpisodeConfig
from aer.episode.reward import GRASP_BONUS, grasped_from_reward
from aer.preflight import REPO_ROOT
from aer.pushdata.collect import CollectConfig, _record, collect_pile, write_manifest
from aer.pushdata.labels import pile_examples
from aer_tasks.clutter import ClutterConfig

pytestmark = pytest.mark.render

PROXY = EpisodeConfig(task=ClutterConfig(num_objects=6, asset_set="proxy", target_visibility_range=(0.01, 0.9)))


@pytest.fixture(scope="module")
def env():
    from aer.episode.env import AEReorientEnv

    env = AEReorientEnv(PROXY, seed=11)
    yield env
    env.close()


def test_a_branch_is_the_envs_push_and_relabelling_gives_the_envs_reward(env):
    from aer.episode.branching import Brancher, object_poses, valid_actions

    env.set_seed(11)
    env.reset()
    brancher = Brancher(env.task, PROXY, perceiver=env.perceiver)
    point = brancher.save(env.decision_seed())
    outcome = next(o for o in (brancher.try_push(point, a) for a in valid_actions(point, 8, np.random.default_rng(0))) if o.push.swept)
    brancher.restore(point)
    after_push = []  # the step's view after the push (a failed grasp looks again, after the arm may have touched the pile)
    env.on_pushed = lambda: after_push.append((object_poses(env.task), int((env._view.frame.segmentation == env._view.target_id).sum()), env.state.visibility))
    try:
        step = env.step(TensorDict({"action": torch.tensor(outcome.action)}, []))
    finally:
        env.on_pushed = None
    reward = float(step["next", "reward"])
    (poses, visible, visibility), = after_push
    assert env.state.last_push.moved == outcome.push.moved and np.array_equal(poses, outcome.object_poses)  # the physics, bit for bit
    assert visible == outcome.after.visible[outcome.target_index]  # the same RGB-D camera on the same state: pixel for pixel
    # The env's visibility counts the visible pixels with the visibility camera's tiles, the branch with the RGB-D
    # camera's whole view: equal here, one edge pixel apart on CI's CPU (0.93177 vs 0.93153, ~4,000 pixels).
    assert visibility == pytest.approx(outcome.visibility_after, abs=2.0 / outcome.after.alone[outcome.target_index])
    record = _record([point], [(0, outcome)], {"seed": 11, "scene": point.scene.to_json(), "commit": "", "skipped": ""})
    labels = pile_examples(record, PROXY.change_cells, "none", None)
    own = labels["reward"][labels["own"]]
    assert len(own) == 1 and own[0] == pytest.approx(reward - GRASP_BONUS * grasped_from_reward(reward), abs=1e-6)
    assert labels["target"].tolist() == sorted(labels["target"].tolist()) and len(labels["target"]) >= 2  # other objects too


@pytest.mark.slow
def test_a_collected_pile_regenerates_its_observations_and_loads_as_env_tensordicts(env, tmp_path):
    from aer.learning.replay import compact, expand
    from aer.pushdata.dataset import ObservationCache, PushDataset, regenerate
    from aer.pushdata.store import load_pile, pile_path, save_pile

    config = CollectConfig(out_dir=str(tmp_path), piles=1, decisions_per_pile=2, pushes_per_decision=3, episode=PROXY)
    seed = config.first_seed
    record = collect_pile(env, config, seed)
    assert not record.meta["skipped"] and record.num_decisions >= 1 and record.executed.sum() >= 2
    assert (record.arrays["push_grasp"] != "").sum() == record.num_decisions  # one real grasp per decision point
    save_pile(record, pile_path(tmp_path, seed))
    stored = load_pile(pile_path(tmp_path, seed))

    env.set_seed(seed)
    first = env.reset()  # the pile's start, live: what decision point 0 was labelled from
    live = env.state.perception
    regenerated = regenerate(env, stored, stored.arrays["decision_state"][:1])
    assert np.abs(regenerated["height"][0] - live.maps.height).max() <= 1e-3
    for i, obj in enumerate(env.task.objects):
        assert np.array_equal(regenerated["top"][0] == i, live.maps.mask_of(int(obj._objs[0].per_scene_id)))

    manifest = write_manifest(config, "pytest", 0.0)
    assert (manifest["piles"], manifest["pushes"], manifest["executed_pushes"]) == (1, record.num_pushes, int(record.executed.sum()))
    dataset = PushDataset(tmp_path)
    assert dataset.episode == PROXY  # what regenerates the observations, from the manifest
    examples = dataset.examples(PROXY.change_cells, grasp_term="none")
    assert len(examples["action"]) == manifest["labelled_examples"]
    own_start = np.flatnonzero(examples["own"] & (examples["decision"] == 0))[:2]
    batch = dataset.batch(examples, own_start, ObservationCache(tmp_path / "cache", PROXY, env))
    assert batch.batch_size == torch.Size([len(own_start)])
    for key in ("height", "target_mask", "action_mask", "visibility"):
        assert torch.allclose(batch[key][0].float(), first[key].float(), atol=1e-3), key
    assert torch.equal(batch["action"], torch.as_tensor(examples["action"][own_start]))
    assert torch.equal(batch["next", "reward"][:, 0], torch.as_tensor(examples["reward"][own_start]))
    assert torch.equal(expand(compact(batch))["action_mask"], batch["action_mask"])  # the replay buffer's stored form


@pytest.mark.slow
def test_an_on_policy_pile_continues_from_the_models_own_pick(env, tmp_path):
    """DAgger's states: with a model, each decision point's last push is the model's pick on that point's
    observation (the one the env gives at the pile's start), after the random pushes the default draws."""
    from aer.learning.fcn import FCNConfig, PushFCN
    from aer.learning.model_io import save_model
    from aer.learning.on_policy import model_pick
    from aer.learning.policies import learned_push

    torch.manual_seed(0)
    network = FCNConfig(width=8, groups=4)
    net = PushFCN(network).eval()
    save_model(net, network, tmp_path / "model.pt")
    base = dict(out_dir=str(tmp_path / "data"), piles=1, decisions_per_pile=1, pushes_per_decision=3, episode=PROXY)
    seed = CollectConfig().first_seed
    config = CollectConfig(**base, model=tmp_path / "model.pt")
    on_policy = collect_pile(env, config, seed, model_pick(config.model))
    env.set_seed(seed)
    first = env.reset()
    pick = learned_push(net, first["height"], first["target_mask"], first["action_mask"])
    actions = on_policy.arrays["push_action"][on_policy.arrays["push_decision"] == 0].tolist()
    assert actions[-1] == pick and len(actions) == 3 and len(set(actions)) == 3
    drawn = collect_pile(env, CollectConfig(**base), seed).arrays["push_action"].tolist()
    assert actions[:2] == [a for a in drawn if a != pick][:2]  # the same random draws before it


def test_piles_with_a_model_are_refused_by_the_plain_collector_and_need_the_model_file(tmp_path):
    from aer.config import ConfigError
    from aer.learning.on_policy import collect_on_policy
    from aer.pushdata.collect import collect

    config = CollectConfig(out_dir=str(tmp_path / "data"), piles=1, model=tmp_path / "missing.pt")
    with pytest.raises(ConfigError, match="aer.learning.on_policy.collect_on_policy"):
        collect(config, progress=False)
    with pytest.raises(ConfigError, match="missing.pt is not a file"):
        collect_on_policy(config, progress=False)
    assert not (tmp_path / "data").exists()  # refused before anything was written


def test_workers_share_the_cores_out(monkeypatch):
    """Each of k workers gets cores // k renderer and math threads, never 0."""
    from aer import preflight
    from aer.jobs import worker_environment

    monkeypatch.setattr(preflight, "cpu_count", lambda: 2)
    assert worker_environment(1, cores=1)["LP_NUM_THREADS"] == "1"  # a Ray task's one CPU
    assert worker_environment(1)["LP_NUM_THREADS"] == "2"
    assert worker_environment(2)["OMP_NUM_THREADS"] == "1"
    assert worker_environment(3)["LP_NUM_THREADS"] == "1"


def test_a_pile_without_a_decision_point_is_recorded_with_empty_arrays(tmp_path):
    """A pile whose first look has no valid push (training pile 600578 crashed the collector) is a record
    with no decision points and no pushes, not an error."""
    scene = {"objects": [{"model_id": "003_cracker_box", "pose": [0.0] * 7}] * 3, "target_index": 0}
    record = _record([], [], {"seed": 600578, "scene": scene, "commit": "", "skipped": "no_valid_push"})
    assert record.num_decisions == 0 and record.num_pushes == 0
    assert record.arrays["decision_state"].shape == (0, 0) and record.arrays["decision_poses"].shape == (0, 3, 7)
    from aer.pushdata.store import load_pile, save_pile

    save_pile(record, tmp_path / "600578.npz")
    loaded = load_pile(tmp_path / "600578.npz")
    assert loaded.num_decisions == 0 and loaded.meta["skipped"] == "no_valid_push"
    assert len(pile_examples(loaded, 200, "none", None)["action"]) == 0


def test_the_committed_datasets_match_their_manifests_checksums():
    import json

    from aer.pushdata.store import pile_checksums

    for folder in (REPO_ROOT / "data" / "push_data", REPO_ROOT / "data" / "push_data_val"):
        manifest = json.loads((folder / "manifest.json").read_text())
        assert pile_checksums(folder) == manifest["checksums"], folder
        assert len(manifest["checksums"]) == manifest["piles"] == len(manifest["seeds"]["collected"]), folder
