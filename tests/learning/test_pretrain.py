"""Pre-training on the push dataset: state groups, the Q of a group's pushes in both network modes, the
rotation augmentation, and a resumed run making the same updates as an uninterrupted one."""

import numpy as np
import pytest
import torch

from aer.config import ConfigError
from aer.geometry import ROI, decode_action, encode_action
from aer.learning.fcn import FCNConfig, PushFCN
from aer.learning.pretrain import PretrainConfig, _spearman
from aer.learning.push_groups import state_groups, turn_batch


@pytest.mark.parametrize("directions", ["channels", "rotate"])
def test_q_of_a_groups_pushes_is_the_full_q_map_read_at_them(directions):
    torch.manual_seed(0)
    net = PushFCN(FCNConfig(directions=directions)).eval()
    height, mask = torch.rand(2, 1, ROI, ROI) * 0.1, (torch.rand(2, 1, ROI, ROI) > 0.9).float()
    action = torch.tensor([[encode_action(0, 100, 90), encode_action(3, 120, 130), -1],
                           [encode_action(15, 112, 112), encode_action(4, 60, 150), encode_action(3, 100, 100)]])
    with torch.no_grad():
        full, part = net(height, mask), net.q_at(height, mask, action)
    expected = torch.where(action >= 0, full.gather(1, action.clamp(min=0)), 0.0)
    assert torch.allclose(part, expected, atol=1e-6) and (part[action >= 0] != 0).all()


def test_turning_a_batch_moves_each_push_with_the_maps():
    """A block at the push's start cell is still under the turned push's start, which points 4 directions
    (90 deg) on; turning back by 12 more gives the push it was."""
    maps = torch.zeros(1, 2, ROI, ROI)
    maps[0, :, 140:150, 60:70] = 0.1  # a 2 cm block off the centre
    action = torch.tensor([[encode_action(2, 145, 65), -1]])
    turned_maps, turned = turn_batch(maps, action, torch.tensor([4]))
    direction, row, col = decode_action(int(turned[0, 0]))
    assert int(direction) == 6 and turned[0, 1] == -1
    assert turned_maps[0, :, int(row), int(col)].tolist() == pytest.approx([0.1, 0.1], abs=1e-3)
    _, back = turn_batch(turned_maps, turned, torch.tensor([12]))
    assert int(back[0, 0]) == int(action[0, 0])


def test_mirroring_a_batch_moves_each_push_with_the_maps_and_conjugates_a_turn_to_its_inverse():
    """A block at a push's start is under the mirrored push's start, whose direction is mirrored (2 -> 14);
    mirroring twice is the identity, and mirror . turn(90 deg) . mirror = turn(-90 deg), as in D4."""
    from aer.learning.push_groups import mirror_batch

    maps = torch.zeros(1, 3, ROI, ROI)
    maps[0, :, 140:150, 60:70] = 0.1
    action = torch.tensor([[encode_action(2, 145, 65), encode_action(0, 10, 200), -1]])
    flip = torch.tensor([True])
    flipped_maps, flipped = mirror_batch(maps, action, flip)
    direction, row, col = decode_action(int(flipped[0, 0]))
    assert (int(direction), int(row), int(col)) == (14, 145, ROI - 1 - 65) and flipped[0, 2] == -1
    assert (flipped_maps[0, :, int(row), int(col)] == 0.1).all()
    assert torch.equal(mirror_batch(flipped_maps, flipped, flip)[1], action)
    assert torch.equal(mirror_batch(maps, action, torch.tensor([False]))[1], action)
    _, turned = turn_batch(flipped_maps, flipped, torch.tensor([4]))
    _, conjugate = mirror_batch(maps, turned, flip)
    assert torch.equal(conjugate, turn_batch(maps, action, torch.tensor([12]))[1])


def test_examples_group_by_state_and_target_with_refused_pushes_marked():
    examples = {  # pile 7: decision 0 has 3 pushes for target 1 (one refused) and 1 for target 2; decision 1 one push
        "pile": np.array([7, 7, 7, 7, 7]), "decision": np.array([0, 1, 0, 0, 0]), "target": np.array([1, 1, 2, 1, 1]),
        "action": np.array([10, 11, 12, 13, 14]), "reward": np.array([0.3, 0.1, 0.5, 0.0, -0.1], np.float32),
        "own": np.array([True, True, False, True, True]), "executed": np.array([True, True, True, False, True]),
        "moved": np.array([True, True, True, False, False]),
        "visibility_before": np.full(5, 0.2, np.float32), "visibility_after": np.array([0.4, 0.25, 0.6, 0.3, 0.1], np.float32),
    }
    groups = state_groups(examples)
    assert len(groups) == 3 and groups["action"].shape == (3, 3)
    assert groups["decision"].tolist() == [0, 0, 1] and groups["target"].tolist() == [1, 2, 1] and groups["own"].tolist() == [True, False, True]
    assert groups["action"][0].tolist() == [10, 13, 14] and groups["action"][1].tolist() == [12, -1, -1]
    assert np.allclose(groups["gain"][0], [0.2, 0.0, -0.1]) and groups["executed"][0].tolist() == [True, False, True]
    assert groups["moved"][0].tolist() == [True, False, False] and groups["moved"][1].tolist() == [True, False, False]  # padding moved nothing
    assert groups[groups["own"]]["target"].tolist() == [1, 1] and np.allclose(groups["visibility"], 0.2)


def test_the_group_replay_draws_every_group_once_an_epoch_and_resumes_its_draws(tmp_path):
    from aer.learning.push_groups import group_replay

    examples = {  # 5 groups of one push each
        "pile": np.arange(5), "decision": np.zeros(5, int), "target": np.ones(5, int), "action": np.arange(5) + 100,
        "reward": np.zeros(5, np.float32), "own": np.ones(5, bool), "executed": np.ones(5, bool), "moved": np.ones(5, bool),
        "visibility_before": np.full(5, 0.2, np.float32), "visibility_after": np.full(5, 0.3, np.float32),
    }
    groups = state_groups(examples)
    replay = group_replay(groups, tmp_path / "a", batch_size=2, seed=0)
    first = [replay.sample()["pile"].tolist() for _ in range(2)]
    state = replay.state_dict()
    rest = [replay.sample()["pile"].tolist() for _ in range(3)]
    assert len(set(sum(first, []))) == 4 and set(sum(first, [])) < set(range(5))  # no group twice within an epoch
    resumed = group_replay(groups, tmp_path / "b", batch_size=2, seed=0)
    resumed.load_state_dict(state)
    assert [resumed.sample()["pile"].tolist() for _ in range(3)] == rest  # the same draws after a resume


def test_the_learning_rate_falls_along_a_half_cosine_to_a_twentieth_and_stays():
    from aer.learning.pretrain import lr_factor

    assert [lr_factor(u, 0) for u in (0, 10**6)] == [1.0, 1.0]
    assert [round(lr_factor(u, 100), 4) for u in (0, 50, 100, 1000)] == [1.0, 0.525, 0.05, 0.05]


def test_spearman_averages_tied_ranks():
    assert _spearman(np.array([1.0, 2.0, 3.0]), np.array([10.0, 20.0, 30.0])) == pytest.approx(1.0)
    assert _spearman(np.array([1.0, 1.0, 3.0, 4.0]), np.array([4.0, 3.0, 2.0, 1.0])) == pytest.approx(-0.9486833, abs=1e-6)
    assert np.isnan(_spearman(np.array([1.0, 1.0]), np.array([0.0, 1.0])))


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    """Real piles (proxy objects) in two dataset folders: one training pile and one validation pile."""
    from aer import seeds
    from aer.episode.config import EpisodeConfig
    from aer.episode.env import AEReorientEnv
    from aer.pushdata.collect import CollectConfig, collect_pile, write_manifest
    from aer.pushdata.store import pile_path, save_pile
    from aer_tasks.clutter import ClutterConfig

    root = tmp_path_factory.mktemp("push_data")
    proxy = EpisodeConfig(task=ClutterConfig(num_objects=6, asset_set="proxy", target_visibility_range=(0.01, 0.9)))
    env = AEReorientEnv(proxy, seed=seeds.PUSH_DATA.first)
    for name, first in (("train", seeds.PUSH_DATA.first), ("val", seeds.PUSH_VALIDATION_FIRST)):
        config = CollectConfig(out_dir=str(root / name), first_seed=first, piles=1, decisions_per_pile=1, pushes_per_decision=4, episode=proxy)
        save_pile(collect_pile(env, config, first), pile_path(root / name, first))
        write_manifest(config, "pytest", 0.0)
    env.close()
    return root


@pytest.mark.render
def test_pretraining_on_collected_piles_resumes_to_the_same_weights(collected, tmp_path):
    """Four updates in one go and two then a resume to four give bit-identical weights (with a decaying
    learning rate, so the schedule resumes too); the validation curve has a row per validation."""
    import json

    from aer.learning.model_io import load_model
    from aer.learning.pretrain import pretrain

    def run(updates: int, resume=None):
        config = PretrainConfig(dataset=collected / "train", validation=collected / "val", cache_dir=tmp_path / "cache", grasp_term="none",
                                updates=updates, lr_decay_updates=3, states_per_update=2, max_visibility=1.01, validate_every=2, runs_root=tmp_path / "runs",
                                resume=resume, network=FCNConfig(width=8), wandb=False)
        return pretrain(config, progress=False)

    straight = run(4)
    halted = run(2)
    assert run(4, resume=halted) == halted
    for a, b in zip(load_model(straight / "last.pt").state_dict().values(), load_model(halted / "last.pt").state_dict().values()):
        assert torch.equal(a, b)
    curve = [json.loads(line) for line in (halted / "curve.jsonl").read_text().splitlines()]
    assert [row["update"] for row in curve] == [2, 4] and curve[0]["states"] == 1 and -1 <= curve[1]["spearman"] <= 1
    assert (halted / "model.pt").is_file()


@pytest.mark.render
def test_group_inputs_are_the_envs_maps_then_the_objects_outlines_or_the_targets_whole_footprint(collected, tmp_path):
    from aer.learning.pretrain import load_groups
    from aer.learning.push_groups import group_inputs
    from aer.pushdata.dataset import ObservationCache
    from aer.vision.heightmap import boundaries

    data, groups = load_groups(collected / "train", grasp_term="none")
    cache = ObservationCache(tmp_path / "cache", data.episode)
    part = groups[:2]
    two, three = group_inputs(data, cache, part), group_inputs(data, cache, part, ["object_edges"])
    assert two.shape == (2, 2, ROI, ROI) and three.shape == (2, 3, ROI, ROI) and torch.equal(three[:, :2], two)
    record = data.piles[int(part["pile"][0])]
    from aer.geometry import RoiWindow

    window = RoiWindow(*(int(v) for v in record.arrays["decision_windows"][int(part["decision"][0]), int(part["target"][0])]))
    top = window.crop(cache.maps(record, int(part["pile"][0]))["top"][int(part["decision"][0])])
    assert np.array_equal(three[0, 2].numpy() > 0, boundaries(top)) and np.array_equal(three[0, 1].numpy() > 0, top == int(part["target"][0]))
    assert 0 < three[0, 2].mean() < 0.5  # some outlines, mostly not
    footprints = group_inputs(data, cache, part, ["target_footprint"])[:, 2].numpy() > 0
    mask = two[:, 1].numpy() > 0
    assert footprints[mask].mean() > 0.97  # the target's whole footprint holds the cells where it is seen on top (but the rim's)
    assert footprints.sum() >= mask.sum() and footprints[0].mean() < 0.5


@pytest.mark.render
def test_a_policy_that_picks_a_recorded_push_gains_what_the_collector_recorded(collected):
    """The validation push choice rebuilds the start state exactly: replaying the pile's first recorded
    executed push through it gives that push's recorded gain, and the random pushes are the record's."""
    from aer.episode.branching import visibilities
    from aer.evaluation.policy_push import PolicyPushConfig, run
    from aer.pushdata.dataset import PushDataset

    record = next(iter(PushDataset(collected / "val").piles.values()))
    first = int(np.flatnonzero(record.executed)[0])
    target = int(record.meta["scene"]["target_index"])
    before = visibilities(record.arrays["decision_visible"][0], record.arrays["decision_alone"][0])[target]
    recorded = visibilities(record.arrays["push_visible"][first], record.arrays["push_alone"][first])[target] - before
    replay = lambda height, target_mask, action_mask: int(record.arrays["push_action"][first])  # noqa: E731
    (row,) = run(PolicyPushConfig(dataset=collected / "val"), progress=False, policy=replay)
    assert row["same_start"] and row["executed"] and row["picks"] == 1
    assert row["gain"] == pytest.approx(float(recorded), abs=1e-9)
    assert len(row["random_gains"]) == int(record.executed.sum())


def test_a_rotate_batch_with_no_push_left_gives_no_q_pass():
    """Every push of a rotate-mode batch can turn out of its ROI; q_at must then not fail (the loop skips the step)."""
    net = PushFCN(FCNConfig(directions="rotate"))
    q = net.q_at(torch.zeros(2, 1, ROI, ROI), torch.zeros(2, 1, ROI, ROI), torch.full((2, 3), -1))
    assert q.shape == (2, 3) and (q == 0).all()


def test_a_dataset_of_two_folders_holds_both_folders_piles_and_refuses_a_seed_in_both(collected, tmp_path):
    """The on-policy piles train beside the push data as one dataset: every pile of each folder, by seed,
    each with its folder; a pile seed in two folders is refused, as is pretraining on validation piles."""
    from aer import seeds
    from aer.learning.pretrain import pretrain
    from aer.pushdata.dataset import PushDataset

    both = PushDataset(collected / "train", collected / "val")
    assert list(both.piles) == [seeds.PUSH_VALIDATION_FIRST, seeds.PUSH_DATA.first]
    assert both.folder_of == {seeds.PUSH_VALIDATION_FIRST: collected / "val", seeds.PUSH_DATA.first: collected / "train"}
    assert set(both.examples(grasp_term="none")["pile"]) == set(both.piles)
    assert both.episode == PushDataset(collected / "train").episode
    with pytest.raises(ValueError, match="in both"):
        PushDataset(collected / "train", collected / "train")
    config = PretrainConfig(dataset=collected / "train", more_data=(collected / "val",), validation=collected / "val", grasp_term="none",
                            runs_root=tmp_path / "runs", wandb=False)
    with pytest.raises(ConfigError, match="outside the training seeds"):
        pretrain(config, progress=False)
    assert not (tmp_path / "runs").exists()  # refused before its run folder is made
