"""The TorchRL exploration env: specs, rewards and ending rules in episodes on the proxy objects."""

from dataclasses import replace

import pytest
import torch

from aer.episode.config import EpisodeConfig
from aer.episode.env import AEReorientEnv
from aer.episode.reward import CHANGE_BONUS, GRASP_BONUS, LARGE_GAIN_REWARD, NO_GAIN_REWARD, VISIBILITY_GAIN_STEPS, VISIBILITY_LOSS_REWARD
from aer_tasks.clutter import ClutterConfig

PROXY_PILE = ClutterConfig(num_objects=8, asset_set="proxy")


@pytest.mark.render
@pytest.mark.slow
def test_env_passes_check_env_specs_and_runs_pushes():
    from torchrl.envs.utils import check_env_specs

    # one push, so the episode ends at its first executed push; unplannable draws come before it
    env = AEReorientEnv(EpisodeConfig(task=PROXY_PILE, max_pushes=1, skip_solved_scenes=True), seed=11)
    try:
        check_env_specs(env)
        td = env.reset()
        assert td["height"].shape == (1, 224, 224) and td["action_mask"].shape == (16 * 224 * 224,)
        torch.manual_seed(0)  # the masked spec draws from torch's global generator
        steps = 0
        while not td["done"]:  # ends at the executed push, or at 20 unplannable ones (a random valid push often is)
            td["action"] = env.action_spec.rand()
            assert td["action_mask"][td["action"]]
            td = env.step(td)["next"]
            steps += 1
            visibility_terms = (VISIBILITY_LOSS_REWARD, NO_GAIN_REWARD, *(r for _, r in VISIBILITY_GAIN_STEPS), LARGE_GAIN_REWARD)
            allowed = [r + extra for r in visibility_terms for extra in (0.0, CHANGE_BONUS, GRASP_BONUS, CHANGE_BONUS + GRASP_BONUS)]
            assert min(abs(td["reward"].item() - a) for a in allowed) < 1e-6, td["reward"]
        assert td["done"] and env.state.end_reason
        assert env.state.pushes == 1 and env.state.unplannable_pushes == steps - 1  # executed or unplannable
        assert env.state.sim_time_s > 0
    finally:
        env.close()


@pytest.mark.render
@pytest.mark.slow
def test_a_training_reset_skips_a_scene_whose_failed_first_grasp_left_nothing_to_explore():
    """Training pile 200021 (5 proxy objects) starts visible; its first grasp misses and knocks the target
    out of sight. Evaluation ends that episode at its reset ('target_out_of_sight'); training takes the next
    scene, as for a solved one: a reset that is already done gave the collector a state with no valid push
    (the debug training run stepped 'action 0 is not a valid push')."""
    episode = EpisodeConfig(task=ClutterConfig(num_objects=5, asset_set="proxy"), max_pushes=2, max_unplannable_pushes=2)
    for skip in (False, True):
        env = AEReorientEnv(replace(episode, skip_solved_scenes=skip), seed=200021)
        try:
            td = env.reset()
            if skip:
                assert not td["done"] and td["action_mask"].any() and env.state.scenes_skipped >= 1
            else:
                assert td["done"] and env.state.end_reason == "target_out_of_sight", env.state.end_reason
        finally:
            env.close()


def distance_map(row, col):
    """(1, 224, 224) distance of each ROI cell from (row, col), cells."""
    rows, cols = torch.meshgrid(torch.arange(224), torch.arange(224), indexing="ij")
    return (((rows - row) ** 2 + (cols - col) ** 2).float().sqrt())[None]


@pytest.mark.render
@pytest.mark.slow
def test_an_unplannable_push_is_not_executed_not_counted_and_leaves_the_action_mask_with_its_neighbours():
    from aer.geometry import NUM_DIRECTIONS, ROI, decode_action
    from aer.skills.motion import MotionConfig

    # no time for the joint-space planner: every push is unplannable at its approach, before the arm moves
    starved = MotionConfig(rrt_time_s=1e-6)
    config = EpisodeConfig(task=PROXY_PILE, max_pushes=3, max_unplannable_pushes=2, skip_solved_scenes=True, motion=starved)
    env = AEReorientEnv(config, seed=11)
    try:
        td = env.reset()
        grasp_before, time_before = env.state.last_grasp, env.state.sim_time_s
        before = td["action_mask"].reshape(NUM_DIRECTIONS, ROI, ROI).clone()
        valid = torch.nonzero(td["action_mask"]).flatten()
        action = int(valid[len(valid) // 2])
        td["action"] = torch.tensor(action)
        out = env.step(td)["next"]
        assert env.state.last_push.status == "no_plan_approach" and not env.state.last_push.swept
        assert out["reward"].item() == 0.0 and not out["done"]
        assert env.state.pushes == 0 and env.state.unplannable_pushes == 1  # not a push of the budget
        assert env.state.last_grasp is grasp_before and env.state.sim_time_s == time_before  # no grasp, no motion
        assert torch.equal(out["height"], td["height"])  # the scene is as it was
        after = out["action_mask"].reshape(NUM_DIRECTIONS, ROI, ROI)
        direction, row, col = decode_action(action)
        blocked = torch.nonzero(before & ~after)  # (direction, row, col) of the pushes taken out
        radius_cells = config.unplannable_radius_m / 0.002
        distance = ((blocked[:, 1:] - torch.tensor([row, col])) ** 2).sum(1).float().sqrt()
        assert not after[direction, row, col] and (blocked[:, 0] == direction).sum() > 50  # the push and its neighbours are out
        assert len(set(blocked[:, 0].tolist())) > 1  # the approach failed: other directions from there too
        assert distance.max() <= radius_cells + 1e-6  # and only pushes starting within the radius
        assert torch.equal(before & ~after, before & (distance_map(row, col) <= radius_cells))  # the arm never moved: nothing else changed
        with pytest.raises(ValueError, match="not a valid push"):
            env.step(out.set("action", torch.tensor(action)))
        second = int(torch.nonzero(out["action_mask"]).flatten()[0])
        last = env.step(out.set("action", torch.tensor(second)))["next"]  # the second unplannable push spends the budget
        assert last["done"] and last["truncated"] and env.state.end_reason == "unplannable_budget_spent"
        assert env.state.pushes == 0 and env.state.unplannable_pushes == 2
    finally:
        env.close()


def _outcome(status: str, moved: tuple[int, ...], direction: int = 3, start_xy=(0.5, 0.1)):
    from aer.skills.push import PushOutcome

    return PushOutcome(status, "", direction, start_xy, 0.19 if status not in ("no_plan_approach", "no_plan_descend", "no_plan_push") else 0.0,
                       0.0, moved, 9.0, 0.1)


def test_a_push_that_left_the_scene_as_it_was_stays_out_of_the_mask_until_one_changes_it():
    from aer.episode.env import masked_after

    earlier = [(None, (0.4, 0.0))]
    assert masked_after(earlier, _outcome("ok", moved=(2,))) == []  # the scene changed: every push may be tried again
    assert masked_after(earlier, _outcome("ok", moved=())) == [*earlier, (3, (0.5, 0.1))]  # swept, moved nothing
    assert masked_after(earlier, _outcome("no_plan_lift", moved=(2,))) == [*earlier, (3, (0.5, 0.1))]  # failed
    assert masked_after([], _outcome("no_plan_push", moved=())) == [(3, (0.5, 0.1))]  # its direction only
    assert masked_after([], _outcome("no_plan_approach", moved=())) == [(None, (0.5, 0.1))]  # every direction there
