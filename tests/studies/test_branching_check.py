"""The branching check's report: spreads and identity from synthetic branch outcomes (no simulator)."""

from dataclasses import replace

import numpy as np
import pytest

from aer.config import ConfigError
from aer.episode.branching import BranchOutcome, ObjectViews
from aer.skills.push import PushOutcome
from studies.branching_check.study import BranchingCheckConfig, spread, write_report


def outcome(visibility: float, shift_m: float = 0.0, restore_s: float = 0.005) -> BranchOutcome:
    poses = np.zeros((3, 7), np.float32)
    poses[:, 3] = 1.0
    poses[0, 0] = shift_m
    push = PushOutcome("ok", "", 3, (0.1, 0.2), 0.18, 0.001, (0,), 5.1, 0.4)
    before = ObjectViews(np.zeros((3, 7), np.float32), np.array([20, 50, 50]), np.array([100, 50, 50]))
    after = ObjectViews(poses, np.array([round(100 * visibility), 50, 50]), np.array([100, 50, 50]))
    return BranchOutcome(
        action=7, push=push, target_index=0, before=before, after=after, changed_cells=np.array([300, 0, 0]), target_seen=True,
        physics_fault="", sim_state_after={}, grasp=None, restore_wall_s=restore_s, push_wall_s=1.5,
    )


def test_spread_measures_the_visibility_range_and_the_largest_position_difference():
    same = spread([outcome(0.5), outcome(0.5)])
    assert same["identical"] and same["range_pts"] == 0 and same["max_position_mm"] == 0
    apart = spread([outcome(0.5), outcome(0.45, shift_m=0.002)])
    assert not apart["identical"]
    assert apart["range_pts"] == pytest.approx(5.0) and apart["max_position_mm"] == pytest.approx(2.0, abs=1e-3)


def test_the_report_has_a_row_per_method_and_per_push(tmp_path):
    config = BranchingCheckConfig(piles=1, pushes=1, repeats=2, out=tmp_path / "branching.md")
    runs = {("state_dict", 7): [outcome(0.5), outcome(0.4, 0.01)], ("fresh_physx", 7): [outcome(0.5), outcome(0.5)],
            ("rebuild", 7): [replace(outcome(0.5), restore_wall_s=1.0)] * 2}
    write_report([{"seed": 300200, "visibility": 0.2, "actions": [7], "runs": runs}], config, "python -m studies.branching_check", 60.0)
    text = config.out.read_text()
    assert "`python -m studies.branching_check`" in text
    assert "| state_dict | 0 of 1 |" in text and "| fresh_physx | 1 of 1 |" in text and "| rebuild | 1 of 1 |" in text
    assert "bit-identical outcomes for 1 of 1 pushes" in text
    assert text.count("| 300200 (0.200) | 7 |") == 3


def test_the_check_refuses_seeds_outside_validation():
    with pytest.raises(ConfigError, match="first_seed"):
        BranchingCheckConfig(first_seed=5)
