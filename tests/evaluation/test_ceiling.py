"""The ceiling report's numbers from per-state records: best and mean push, twins, shares."""

import json

import numpy as np
import pytest

from aer.config import ConfigError
from aer.evaluation.ceiling import CeilingConfig
from aer.evaluation.ceiling_report import spearman, summarize, write_report


def state(seed: int, gains: list[float], twin_gains: dict[str, float]) -> dict:
    pushes = [{"action": i, "status": "ok", "gain": g, "reward": 0.5 if g >= 0.3 else 0.1, "object_gains": [g, 0.0, -g]} for i, g in enumerate(gains)]
    twins = {k: {"of": 0 if k != "best_cell" else int(np.argmax(gains)), "gain": v} for k, v in twin_gains.items()}
    return {"seed": seed, "skipped": "", "start_visibility": 0.2, "pushes": pushes, "twins": twins, "repeat_identical": True, "wall_s": 30.0}


def test_a_ceiling_needs_held_out_seeds():
    with pytest.raises(ConfigError, match="ceiling seed"):
        CeilingConfig(first_seed=300_000)


def test_spearman_handles_ties_and_short_samples():
    assert spearman(np.array([1.0, 2.0, 3.0]), np.array([10.0, 20.0, 30.0])) == pytest.approx(1.0)
    assert spearman(np.array([1.0, 1.0, 2.0, 3.0]), np.array([3.0, 3.0, 2.0, 1.0])) == pytest.approx(-1.0)
    assert np.isnan(spearman(np.array([1.0]), np.array([1.0])))


def test_the_summary_gives_each_states_best_and_mean_and_the_twins(tmp_path):
    states = [state(1, [0.1, 0.4, -0.1, 0.0], {"repeat": 0.1, "cell": 0.12, "direction": 0.0, "best_cell": 0.35}),
              state(2, [0.2, 0.0, 0.0, 0.2], {"repeat": 0.2, "cell": 0.18, "direction": 0.3, "best_cell": 0.2})]
    n = summarize(states)
    assert n["states"] == 2 and n["pushes"] == 8
    assert n["best_mean"] == pytest.approx((40 + 20) / 2) and n["mean_mean"] == pytest.approx((10 + 10) / 2)
    assert n["gain_share"]["> 0"] == pytest.approx(4 / 8) and n["gain_share"]["< 0"] == pytest.approx(1 / 8)
    assert n["twins"]["repeat"]["median_abs_diff"] == 0.0 and n["twins"]["best_cell"]["mean_of"] == pytest.approx(30.0)
    assert n["twins"]["cell"]["median_abs_diff"] == pytest.approx(2.0)
    folder = tmp_path / "ceiling"
    folder.mkdir()
    (folder / "states-700000.jsonl").write_text("".join(json.dumps(s) + "\n" for s in states) + json.dumps({"seed": 3, "skipped": "no_valid_push"}) + "\n")
    write_report(folder, tmp_path / "ceiling.md", "python scripts/ceiling.py", "abc1234")
    text = (tmp_path / "ceiling.md").read_text()
    assert "2 start states" in text and "| gain, points (mean over states) | 30.0 | 10.0 | 20.0 |" in text
    assert (tmp_path / "ceiling.png").stat().st_size > 1000 and json.loads((tmp_path / "ceiling.json").read_text())["states"] == 2


@pytest.mark.render
@pytest.mark.slow
def test_each_state_is_a_job_and_a_rerun_measures_only_the_seeds_without_a_record(tmp_path):
    from aer.episode.config import EpisodeConfig
    from aer.evaluation.ceiling import measure
    from aer_tasks.clutter import ClutterConfig

    episode = EpisodeConfig(task=ClutterConfig(num_objects=6, asset_set="proxy", target_visibility_range=(0.01, 0.9)))
    config = CeilingConfig(states=2, pushes=2, episode=episode, out_dir=tmp_path / "states", workers=2)
    path = measure(config, progress=False)
    records = [json.loads(line) for line in path.read_text().splitlines()]
    measured = sorted(r["seed"] for r in records if not r["skipped"])
    assert len(measured) == 2 and sorted(r["seed"] for r in records) == list(range(config.first_seed, max(measured) + 1))
    assert all(len(r["pushes"]) == 2 and r["repeat_identical"] for r in records if not r["skipped"])
    first = path.read_text()
    path.write_text(first + '{"seed": 1, "skip')  # a torn last line, as a killed driver leaves
    measure(config, progress=False)  # nothing is missing: no job runs, and the torn line goes
    assert path.read_text() == first
