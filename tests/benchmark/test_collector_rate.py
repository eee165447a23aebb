"""The branching collector's rates: counted over the span from the first pile's start to the last pile's end."""

import numpy as np
import pytest

from aer.benchmark.collector_rate import collector_rates
from aer.geometry import encode_action
from aer.pushdata.store import PileRecord, pile_path, save_pile


def pile(started: float, statuses: list[str]) -> PileRecord:
    """Two objects (both targets), one decision point, one push per status; 1 s of timings each."""
    p = len(statuses)
    arrays = {
        "decision_seed": np.array([1]), "decision_visible": np.array([[30, 80]], np.int32), "decision_alone": np.array([[100, 100]], np.int32),
        "decision_windows": np.array([[[100, 100], [100, 100]]], np.int16), "push_decision": np.zeros(p, np.int32),
        "push_action": np.full(p, int(encode_action(2, 50, 50))), "push_status": np.array(statuses), "push_grasp": np.array([""] * p),
        "push_visible": np.full((p, 2), 50, np.int32), "push_alone": np.full((p, 2), 100, np.int32), "push_changed_cells": np.zeros((p, 2), np.int32),
        "push_timing_s": np.tile(np.array([[0.01, 0.3, 0.7, 0.29]], np.float32), (p, 1)), "push_wall_s": np.ones(p, np.float32),
        "push_sim_time_s": np.full(p, 5.0, np.float32),
    }
    scene = {"target_index": 0, "objects": [{"model_id": "003_cracker_box"}, {"model_id": "004_sugar_box"}]}
    return PileRecord(arrays, {"scene": scene, "started": started, "finished": started + 30.0, "wall_s": 30.0, "state_layout": []})


def test_rates_count_executed_pushes_and_their_labels_over_the_collection_span(tmp_path):
    save_pile(pile(1000.0, ["ok", "ok", "no_plan_approach"]), pile_path(tmp_path, 600_000))
    save_pile(pile(1030.0, ["ok"]), pile_path(tmp_path, 600_001))
    rates = collector_rates(tmp_path)
    assert rates["span_s"] == 60.0 and rates["executed"] == 3
    assert rates["examples"] == 3 * 2 + 1  # every executed push labels both objects; the unplannable one only the target
    assert rates["pushes_per_min"] == pytest.approx(3.0) and rates["examples_per_min"] == pytest.approx(7.0)
    assert rates["push_ms"]["primitive"] == pytest.approx(700.0) and rates["pile_overhead_s"] == pytest.approx(28.0)
