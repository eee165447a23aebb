"""The shipped scene sets (aer.evaluation.scenes.SCENE_SETS): every registered set is shipped whole, its
piles lie in their visibility band, their seeds in registered ranges of the set's role and in no other
set, and a saved pile replays within 1 mm on the real simulator."""

import gymnasium as gym
import numpy as np
import pytest

from aer import seeds
from aer.evaluation.scenes import SCENE_SETS
from aer_tasks.envs import TASK_ID
from aer_tasks.scene_file import load_scene
from aer_tasks.scene_sets import scene_set_paths, shipped_scene_sets


def test_every_registered_set_is_shipped_whole_and_inside_its_band():
    assert set(SCENE_SETS) <= set(shipped_scene_sets())
    for name, registered in SCENE_SETS.items():
        specs = [load_scene(p) for p in scene_set_paths(name)]
        assert len(specs) == registered.count, name
        for spec in specs:
            assert len(spec.model_ids) == 12 and 0.01 <= spec.target_visibility <= registered.max_visibility, (name, spec.seed)


def test_scene_seeds_lie_in_ranges_of_their_role_and_no_two_sets_share_one():
    owner: dict[int, str] = {}
    for name, registered in SCENE_SETS.items():
        for path in scene_set_paths(name):
            seed = load_scene(path).seed
            assert seed >= registered.first_seed and seeds.range_of(seed).role == registered.role, (name, seed)
            assert seeds.range_of(seed) not in (seeds.TRAINING, seeds.PUSH_DATA), (name, seed)
            assert seed not in owner, f"seed {seed} is in {owner.get(seed)} and {name}"
            owner[seed] = name
    from studies import manifest

    place_chain = [seed for report in manifest("place_chain")["reports"] for seed in range(report["first_seed"], report["first_seed"] + 100)]
    assert len(set(place_chain)) == 500  # the five sets of piles the downstream chain is measured on never overlap
    assert not set(owner) & set(place_chain)  # the validation piles the downstream chain was tuned on, and its fresh ones
    assert all(seeds.range_of(seed) is seeds.VALIDATION for seed in place_chain)


def test_unknown_scene_set_names_the_shipped_ones():
    with pytest.raises(ValueError, match="no shipped scene set 'hard'.*challenging"):
        scene_set_paths("hard")


@pytest.mark.render
@pytest.mark.slow
def test_the_first_scene_of_every_set_replays_within_1mm():
    env = gym.make(TASK_ID, num_objects=12)
    try:
        for name in SCENE_SETS:
            path = scene_set_paths(name)[0]
            spec = load_scene(path)
            env.reset(options={"scene": str(path)})
            replayed = env.unwrapped.current_scene()
            assert replayed.model_ids == spec.model_ids and replayed.target_index == spec.target_index, name
            assert np.abs(replayed.poses[:, :3] - spec.poses[:, :3]).max() < 1e-3, name
            assert abs(replayed.target_visibility - spec.target_visibility) < 0.01, name
    finally:
        env.close()
