"""studies.observation_ceiling: the report's agreement between a start's and a twin's gains (hand-made
records), and a real nudge that moves every object of a real proxy pile by about what it was told."""

import numpy as np
import pytest

from studies.observation_ceiling.study import write_report


def twin(shift_m, gains, diff=1.0):
    return {"shift_m": shift_m, "turn_deg": 0.0, "visibility": 0.3, "same_window": True, "height_diff_mm_mean": diff, "cells_over_2mm": 0.01,
            "gains": gains}


def test_the_report_ranks_each_twins_gains_against_the_starts_over_the_pushes_executed_in_both(tmp_path):
    start = [0.1, 0.2, 0.3, 0.4, None]
    records = [
        {"seed": 1, "skipped": "", "actions": [0, 1, 2, 3, 4], "start": start,
         "nudged": [twin(0.0, [0.1, 0.2, 0.3, 0.4, 0.9]), twin(0.002, [0.4, 0.3, 0.2, 0.1, None], diff=3.0)]},
        {"seed": 2, "skipped": "", "actions": [0, 1, 2, 3, 4], "start": start,
         "nudged": [twin(0.0, [0.1, 0.2, 0.4, 0.3, None]), twin(0.002, [None, 0.3, 0.2, 0.1, 0.5], diff=5.0)]},
        {"seed": 3, "skipped": "solved", "nudged": []},
    ]
    text = write_report(records, tmp_path / "report.md", "cmd").read_text()
    assert "2 validation start states (of 3 piles)" in text
    assert "| 0 mm, 0 deg | 1.00 mm | 1.0 % | 2/2 | 0.900 (0.100) | 2 |" in text  # 1.0 and 0.8
    assert "| 2 mm, 0 deg | 4.00 mm | 1.0 % | 2/2 | -1.000 (0.000) | 2 |" in text  # reversed, the unexecuted left out


@pytest.mark.render
def test_a_nudge_shifts_every_object_of_a_real_pile_by_its_shift_and_turns_it_by_its_turn():
    from aer.episode.branching import object_poses
    from aer.episode.config import EpisodeConfig
    from aer.episode.env import AEReorientEnv
    from aer_tasks.clutter import ClutterConfig
    from aer_tasks.poses import pose_matrix
    from studies.observation_ceiling.study import nudge

    env = AEReorientEnv(EpisodeConfig(task=ClutterConfig(num_objects=4, asset_set="proxy")), seed=0)
    try:
        env.reset()
        before = object_poses(env.task).astype(np.float64)
        nudge(env.task, np.random.default_rng(0), 0.002, 1.0, settle_steps=0)
        after = object_poses(env.task).astype(np.float64)
    finally:
        env.close()
    assert np.allclose(np.linalg.norm(after[:, :2] - before[:, :2], axis=1), 0.002, atol=1e-5) and np.allclose(after[:, 2], before[:, 2], atol=1e-6)
    for b, a in zip(before, after):  # turned about the world vertical: the rotation between them is 1 deg about z
        relative = pose_matrix(a[:3], a[3:])[:3, :3] @ pose_matrix(b[:3], b[3:])[:3, :3].T
        assert np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1, 1))) == pytest.approx(1.0, abs=0.01)
        assert abs(relative[2, 2] - 1) < 1e-6
