"""Relabelling without the simulator: actions move between ROIs, rewards follow the reward module, the
grasp curve is fitted to attempts, state vectors round-trip, records round-trip through their files."""

import numpy as np
import pytest
import torch

from aer.episode.reward import CHANGE_BONUS, GRASP_BONUS, push_reward
from aer.geometry import ROI, decode_action, encode_action
from aer.pushdata.labels import GraspCurve, action_in_roi, pile_examples
from aer.pushdata.store import PileRecord, flatten_state, load_pile, pile_path, save_pile, unflatten_state


def test_an_action_keeps_its_world_start_in_another_roi_and_leaves_when_outside_it():
    action = int(encode_action(5, 100, 30))
    moved = action_in_roi(action, np.array([50, 60]), np.array([40, 80]))
    assert [int(v) for v in decode_action(moved)] == [5, 110, 10]  # the same cell of the 448 grid, direction kept
    assert action_in_roi(action, np.array([50, 60]), np.array([50, 100])) is None  # column 30 - 40 < 0: outside
    assert action_in_roi(action, np.array([50, 60]), np.array([-1, -1])) is None  # out of sight
    assert action_in_roi(int(encode_action(0, ROI - 1, 0)), np.array([0, 0]), np.array([0, 0])) == int(encode_action(0, ROI - 1, 0))


def test_the_grasp_curve_rises_with_visibility_and_is_zero_out_of_sight():
    rng = np.random.default_rng(0)
    visibility = rng.uniform(0, 1, 400)
    success = rng.uniform(0, 1, 400) < visibility  # P(success) = visibility
    curve = GraspCurve.fit(visibility, success)
    assert curve.slope > 2 and curve.attempts == 400
    p = curve(np.array([0.0, 0.2, 0.5, 0.8]))
    assert p[0] == 0.0 and 0.1 < p[1] < p[2] < p[3] < 0.95 and abs(p[2] - 0.5) < 0.1
    with pytest.raises(ValueError, match="successes and failures"):
        GraspCurve.fit(np.array([0.3, 0.6]), np.array([True, True]))


def _record() -> PileRecord:
    """3 objects (the last a wood block), one decision point, two pushes: the first executed (the target
    gains 0.2, object 1 loses 0.3, changed cells 250 / 50), the second unplannable."""
    scene = {"target_index": 0, "objects": [{"model_id": "cracker_box"}, {"model_id": "mustard_bottle"}, {"model_id": "036_wood_block"}]}
    arrays = {
        "decision_state": np.zeros((1, 4), np.float32), "decision_seed": np.array([9]),
        "decision_visible": np.array([[30, 80, 50]], np.int32), "decision_alone": np.array([[100, 100, 50]], np.int32),
        "decision_windows": np.array([[[100, 100], [110, 90], [100, 100]]], np.int16),
        "push_decision": np.array([0, 0], np.int32),
        "push_action": np.array([int(encode_action(2, 50, 50)), int(encode_action(3, 60, 60))]),
        "push_status": np.array(["ok", "no_plan_approach"]), "push_grasp": np.array(["no_seal", ""]),
        "push_visible": np.array([[50, 50, 50], [30, 80, 50]], np.int32), "push_alone": np.array([[100, 100, 50], [100, 100, 50]], np.int32),
        "push_changed_cells": np.array([[250, 50, 250], [0, 0, 0]], np.int32),
    }
    return PileRecord(arrays, {"scene": scene, "state_layout": [["actors/obj_00", 4]]})


def test_every_object_but_the_wood_block_is_labelled_with_the_envs_reward_for_it():
    examples = pile_examples(_record(), change_cells=200, grasp_term="none", curve=None)
    assert examples["target"].tolist() == [0, 1, 0]  # push 0 for objects 0 and 1; the unplannable push for the target only
    assert examples["reward"][0] == pytest.approx(push_reward(0.2, True))  # 0.3 + change bonus
    assert examples["reward"][1] == pytest.approx(push_reward(-0.3, False))  # -0.1, 50 cells are no change
    assert examples["reward"][2] == 0.0
    assert [int(v) for v in decode_action(examples["action"][1])] == [2, 40, 60]  # shifted into object 1's ROI
    assert examples["own"].tolist() == [True, False, True] and examples["grasp_tried"].tolist() == [True, False, False]


def test_the_grasp_term_is_the_real_attempt_for_the_target_and_the_curve_for_the_others():
    curve = GraspCurve(intercept=-2.0, slope=4.0, attempts=10)
    examples = pile_examples(_record(), change_cells=200, grasp_term="curve", curve=curve)
    assert examples["reward"][0] == pytest.approx(0.3 + CHANGE_BONUS)  # its real grasp failed ('no_seal'): no bonus
    assert examples["reward"][1] == pytest.approx(-0.1 + GRASP_BONUS * float(curve(np.array([0.5]))[0]))
    with pytest.raises(ValueError, match="needs a GraspCurve"):
        pile_examples(_record(), change_cells=200, grasp_term="curve", curve=None)


def test_a_state_dict_round_trips_through_its_flat_vector():
    state = {"actors": {"obj_00": torch.arange(13, dtype=torch.float32)[None] / 7}, "articulations": {"panda": torch.ones(1, 27) / 3}}
    flat, layout = flatten_state(state)
    assert flat.shape == (40,) and layout == [["actors/obj_00", 13], ["articulations/panda", 27]]
    back = unflatten_state(flat, layout)
    assert torch.equal(back["actors"]["obj_00"], state["actors"]["obj_00"]) and torch.equal(back["articulations"]["panda"], state["articulations"]["panda"])


def test_a_record_round_trips_through_its_file_and_a_torn_file_is_named(tmp_path):
    record = _record()
    path = pile_path(tmp_path, 600_000)
    save_pile(record, path)
    back = load_pile(path)
    assert all(np.array_equal(back.arrays[k], v) for k, v in record.arrays.items()) and back.meta["scene"] == record.meta["scene"]
    assert not list(path.parent.glob("*.tmp"))
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="600000.npz is not a push-dataset pile record"):
        load_pile(path)
