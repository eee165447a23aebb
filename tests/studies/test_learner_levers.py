"""studies.learner_levers: pre-training runs compared at their best validation, on hand-made run folders."""

import json

import pytest
import yaml

from studies.learner_levers.study import best_validation, report


def run(folder, name, config, rows):
    path = folder / name
    path.mkdir()
    (path / "config.yaml").write_text(yaml.safe_dump(config))
    (path / "curve.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    return path


def row(update, spearman, chosen):
    return {"update": update, "wall_s": 60.0 * update / 500, "spearman": spearman, "chosen_gain_pts": chosen, "mean_gain_pts": 15.0, "best_gain_pts": 45.0}


def test_a_run_is_read_at_its_best_spearman_and_named_by_the_fields_it_changed(tmp_path):
    base = {"name": "a", "rank_loss": "pairwise", "network": {"width": 16, "directions": "rotate"}, "updates": 3000}
    first = run(tmp_path, "base", base, [row(500, 0.20, 24.0), row(1000, 0.26, 27.0), row(1500, 0.25, 30.0)])
    other = run(tmp_path, "wide", {**base, "name": "b", "updates": 8000, "network": {"width": 32, "directions": "rotate"}},
                [row(500, 0.30, 33.0)])
    best = best_validation(first)
    assert (best["update"], best["last_update"], best["wall_min"]) == (1000, 1500, 3.0)
    assert best["headroom"] == pytest.approx(0.4)  # (27 - 15) / (45 - 15)
    text = report([first, other], "python -m studies.learner_levers compare base wide")
    assert "| `base` | (the baseline) | 1000 | 1500 | 0.260 | 27.0 | 15.0 | 45.0 | 40 % | 3.0 |" in text
    assert "| `wide` | network.width: 32 | 500 | 500 | 0.300 | 33.0 | 15.0 | 45.0 | 60 % | 1.0 |" in text  # name and updates are not levers
