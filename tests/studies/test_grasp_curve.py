"""The grasp curve's held-out calibration (studies.grasp_curve.study) on pile records with known odds."""

from types import SimpleNamespace

import numpy as np

from aer.pushdata.store import PileRecord
from studies.grasp_curve.study import calibration, split_attempts


def pile(rng, attempts: int) -> PileRecord:
    """A record with ``attempts`` grasps of target 0 whose odds rise with its visibility: P = sigmoid(-3 + 6 v)."""
    alone = np.full((attempts, 2), 1000, np.int32)
    visibility = rng.uniform(0.05, 1.0, attempts)
    held = rng.random(attempts) < 1 / (1 + np.exp(3 - 6 * visibility))
    visible = np.stack([np.round(visibility * 1000), np.zeros(attempts)], 1).astype(np.int32)
    arrays = {"push_grasp": np.where(held, "ok", "no_seal"), "push_visible": visible, "push_alone": alone}
    return PileRecord(arrays, {"scene": {"target_index": 0}})


def test_a_curve_with_real_signal_beats_the_constant_rate_on_held_out_piles():
    rng = np.random.default_rng(0)
    dataset = SimpleNamespace(piles={seed: pile(rng, 20) for seed in range(40)}, folder="synthetic")
    split = split_attempts(dataset)
    assert len(split["fit"][0]) == len(split["held_out"][0]) == 400
    c = calibration(dataset)
    assert c["log_loss"][0] < c["log_loss"][1] - 0.05 and c["brier"][0] < c["brier"][1]
    assert 4.0 < c["curve"].slope < 8.0
    assert all(r["observed"].low - 0.05 <= r["predicted"] <= r["observed"].high + 0.05 for r in c["bins"])
