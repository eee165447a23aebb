"""Table 1 statistics and figures (aer.evaluation.report) on hand-made records: known intervals, grouping, files."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from aer.evaluation.figures import plot_challenging_visibility, plot_grasp_vs_visibility, plot_success_within_budget
from aer.evaluation.report import (
    budget_rows,
    gain_per_push,
    longest_stall,
    mean_interval,
    paired_rows,
    table1_rows,
    wilson_interval,
    write_table1,
)


def record(method, success, pushes=0, v0=0.5, v1=0.5, t=20.0, scenes="random", n=12, **extra):
    return {"method": method, "success": success, "grasp_success": success or pushes > 1, "pushes": pushes,
            "visibility_start": v0, "visibility_final_grasp": v1, "sim_time_s": t, "scenes": scenes, "num_objects": n, **extra}


def test_wilson_interval_matches_known_values():
    e = wilson_interval(5, 10)
    assert e.value == 0.5 and e.low == pytest.approx(0.2366, abs=1e-4) and e.high == pytest.approx(0.7634, abs=1e-4)
    e = wilson_interval(0, 10)
    assert e.low == 0.0 and e.high == pytest.approx(0.2775, abs=1e-4)
    assert wilson_interval(0, 0).count == 0
    for n in (6, 11, 21, 22):  # rates of 0 and 1 stay inside their interval despite rounding (a figure's error bar is never negative)
        assert wilson_interval(0, n).low == 0.0 and wilson_interval(n, n).high == 1.0


def test_mean_interval_is_student_t():
    e = mean_interval([1.0, 2.0, 3.0])
    assert e.value == 2.0 and e.high - e.value == pytest.approx(4.3027 / np.sqrt(3), abs=1e-3)
    assert mean_interval([]).count == 0 and mean_interval([4.0]).low == 4.0


def test_rows_group_by_setting_and_method_in_paper_order(tmp_path):
    records = [record("random", True, pushes=2, v0=0.2, v1=0.6, t=30.0, commit="abc1234"), record("random", False, pushes=4, v0=0.1, v1=0.3),
               record("none", True, t=10.0), record("none", False), record("none", False, commit="def5678", unplannable_radius_m=0.02),
               record("none", False, commit="fed8765", unplannable_radius_m=0.02, unplannable_pushes=0, max_unplannable_pushes=20),
               record("heuristic", True, scenes="challenging", n=10, scene_file="c0.json"),
               record("none", False, scenes="random", n=6)]
    rows = table1_rows(records)
    assert [(r["setting"], r["method"]) for r in rows] == [
        ("random, 12 objects", "none"), ("random, 12 objects", "random"), ("challenging", "heuristic"), ("random, 6 objects", "none")]
    none, random = rows[0], rows[1]
    assert none["episodes"] == 4 and none["success"].value == pytest.approx(1 / 4)
    assert none["execution_time_s"].value == 10.0 and none["execution_time_s"].count == 1  # successes only
    assert random["gain_per_push"].value == pytest.approx(np.mean([0.4 / 2, 0.2 / 4]))
    assert none["gain_per_push"].count == 0
    assert none["refused_pushes"].value == 0 and none["refused_pushes"].count == 1  # records before the field have none
    assert gain_per_push(records[0]) == pytest.approx(0.2)
    write_table1(rows, tmp_path / "t.md", tmp_path / "t.csv", "cmd", eval_dir=Path("results/archive/validation_dqn/run"))
    text = (tmp_path / "t.md").read_text()
    assert "| random, 12 objects | none | 4 | 0 | 25.0 %" in text and "(1/4)" in text and "`cmd`" in text
    assert "records in `results/archive/validation_dqn/run/`" in text
    table = list(csv.DictReader((tmp_path / "t.csv").open()))
    assert len(table) == 4 and float(table[1]["success_mean"]) == 0.5
    assert random["commits"] == {"abc1234": 1, "not recorded": 1}
    assert "| random, 12 objects | random | abc1234: 1, not recorded: 1 |" in text
    assert none["commits"] == {"not recorded": 2, "def5678": 1, "fed8765": 1}
    assert "- `def5678`: counted as a push; pushes within 2 cm of it masked out" in text
    assert "- `fed8765`: refused: not executed, not counted as a push, masked out within 2 cm, at most 20 per episode" in text


def test_the_code_versions_section_names_the_shared_commit_and_the_rows_off_it(tmp_path):
    records = [record(m, True, commit="abc1234", seed=i) for i in range(2) for m in ("none", "random")]
    write_table1(table1_rows(records), tmp_path / "t.md", tmp_path / "t.csv", "cmd")
    text = (tmp_path / "t.md").read_text()
    assert "Every row ran at `abc1234`." in text and "except" not in text
    assert text.splitlines()[2].endswith("`results/eval/`. Every row ran at `abc1234`.")  # the header names it too
    assert "by commit" not in text  # no record says what happened to a push with no plan
    records += [record("heuristic", True, commit="def5678"), record("heuristic", True, commit="abc1234"), record("none", True, n=6)]
    write_table1(table1_rows(records), tmp_path / "t.md", tmp_path / "t.csv", "cmd")
    assert "Every row ran at `abc1234` except: random, 12 objects / heuristic; random, 6 objects / none." in (tmp_path / "t.md").read_text()


def test_paired_rows_compare_each_method_with_random_on_the_scenes_both_ran(tmp_path):
    random = [record("random", True, pushes=1, v0=0.2, v1=0.4, seed=0), record("random", False, pushes=2, v0=0.1, v1=0.3, seed=1),
              record("random", True, seed=2), record("random", False, pushes=1, seed=3, error="boom")]
    learned = [record("learned", True, pushes=1, v0=0.2, v1=0.7, seed=0), record("learned", True, pushes=1, v0=0.1, v1=0.5, seed=1),
               record("learned", False, seed=2), record("learned", True, pushes=1, seed=3), record("learned", True, seed=9)]
    challenging = [record(m, m == "heuristic", pushes=1, v0=0.1, v1=v, scenes="challenging", scene_file=f"runs/c{i}.json")
                   for i in range(2) for m, v in (("random", 0.3), ("heuristic", 0.6))]
    rows = paired_rows(random + learned + challenging + [record("none", False, seed=0, n=6)])
    assert [(r["setting"], r["method"]) for r in rows] == [("random, 12 objects", "learned"), ("challenging", "heuristic")]
    learned_row, heuristic_row = rows
    assert learned_row["scenes"] == 3 and learned_row["unpaired"] == 2  # seed 3 errored under random, seed 9 ran only under learned
    assert learned_row["success_difference"].value == pytest.approx(0.0) and (learned_row["only_method"], learned_row["only_baseline"]) == (1, 1)
    assert learned_row["mcnemar_p"] == 1.0
    gains = [0.5 - 0.2, 0.4 - 0.1]  # seeds 0 and 1, the scenes both pushed
    assert learned_row["gain_difference"].value == pytest.approx(np.mean(gains)) and learned_row["gain_difference"].count == 2
    assert heuristic_row["scenes"] == 2 and heuristic_row["success_difference"].value == pytest.approx(1.0)
    few = [record("random", False, seed=i) for i in range(3)] + [record("heuristic", i < 2, seed=i) for i in range(3)]
    assert paired_rows(few)[0]["success_difference"].high < 1.0  # a t interval on these 0/1 differences reaches 2.1
    assert heuristic_row["gain_difference"].value == pytest.approx(0.3) and heuristic_row["only_method"] == 2
    write_table1(table1_rows(random + learned), tmp_path / "t.md", tmp_path / "t.csv", "cmd", rows)
    assert "| random, 12 objects | learned | 3 (2) | 0.0 pts [-64.0, 64.0] | 1 / 1 | 1.000 |" in (tmp_path / "t.md").read_text()
    assert "| challenging | heuristic | 2 (0) | 100.0 pts [7.0, 100.0] | 2 / 0 | 0.500 | 30.00 pts [30.00, 30.00] (n=2) |" in (tmp_path / "t.md").read_text()


def test_the_loss_section_splits_each_rows_failures_at_the_grasp_and_names_the_losses_after_it(tmp_path):
    records = [record("random", True, place_status="ok"), record("random", False, pushes=2, place_status="dropped"),
               record("random", False, pushes=2, place_status="placed_off_goal", goal_distance_m=0.004, goal_angle_deg=179.0),
               record("random", False, pushes=2, place_status="dropped"), record("random", False, place_status=None),
               record("random", False, pushes=1, error="boom")]
    (row,) = table1_rows(records)
    assert row["not_grasped"] == 1 and row["place_losses"] == {"dropped": 2, "placed turned > 135 deg": 1}  # the error left out
    assert (row["placed_of_grasped"].value, row["placed_of_grasped"].count) == (0.25, 4)
    write_table1([row], tmp_path / "t.md", tmp_path / "t.csv", "cmd")
    assert "| random, 12 objects | random | 1 | 3 | 25.0 % [4.6, 69.9] (1/4) | dropped 2, placed turned > 135 deg 1 |" in (tmp_path / "t.md").read_text()


def test_the_paired_success_interval_is_newcombes_and_leaves_out_unpaired_scenes():
    """10 scenes both ran: both placed 4, the method alone 3, random alone 1, neither 2; one more scene only
    the method ran (left out, counted). By hand: rates 0.7 and 0.5, difference 0.2; Wilson intervals
    [0.3968, 0.8922] and [0.2366, 0.7634]; phi = (4*2 - 3*1) / sqrt(7*3*5*5) = 0.2182; below =
    sqrt(0.3032^2 - 2 phi 0.3032 * 0.2634 + 0.2634^2) = 0.3556, above = sqrt(0.1922^2 - 2 phi 0.1922 * 0.2634
    + 0.2634^2) = 0.2902: [-0.1556, 0.4902]. McNemar's exact p = 2 * P(X >= 3 | 4, 1/2) = 2 * 5 / 16 = 0.625."""
    outcomes = [(True, True)] * 4 + [(True, False)] * 3 + [(False, True)] + [(False, False)] * 2
    records = [record(m, s, seed=i) for i, pair in enumerate(outcomes) for m, s in zip(("learned", "random"), pair)]
    (row,) = paired_rows(records + [record("learned", True, seed=99)])
    assert (row["scenes"], row["unpaired"], row["only_method"], row["only_baseline"]) == (10, 1, 3, 1)
    e = row["success_difference"]
    assert e.value == pytest.approx(0.2) and e.low == pytest.approx(-0.1556, abs=2e-4) and e.high == pytest.approx(0.4902, abs=2e-4)
    assert row["mcnemar_p"] == pytest.approx(0.625)
    assert row["pushes_difference"].value == 0.0 and row["time_difference"].count == 4  # execution time: the 4 both placed
    one_sided = paired_rows([record(m, m == "random", seed=i) for i in range(6) for m in ("none", "random")])[0]["success_difference"]
    assert one_sided.value == -1.0 and one_sided.low >= -1.0 and one_sided.high > -1.0  # never collapses onto the estimate


def test_figures_are_written(tmp_path):
    records = [record(m, i % 2 == 0, pushes=i % 3, v0=0.1, v1=0.1 + 0.1 * i, scenes="challenging", n=12, scene_file=f"s{i % 3}.json")
               for i, m in enumerate(["none", "random", "heuristic"] * 3)]
    records += [record("none", i % 3 == 0, v0=i / 20, v1=i / 20, n=n) for i in range(20) for n in (6, 12)]
    plot_challenging_visibility(records, tmp_path / "fig7.png")
    plot_grasp_vs_visibility(records, tmp_path / "fig1.png")
    plot_success_within_budget(budget_rows(records), tmp_path / "budget.png")
    assert all((tmp_path / f).stat().st_size > 10_000 for f in ("fig7.png", "fig1.png", "budget.png"))


def test_success_within_a_budget_counts_the_placed_episodes_with_at_most_that_many_pushes_of_all_episodes():
    """4 random episodes: placed after 0, 2 and 4 pushes, and one error; within 0: 1/4, within 1: 1/4, 2 and 3: 2/4, 5 and 10: 3/4."""
    records = [record("random", True, pushes=p, seed=i) for i, p in enumerate((0, 2, 4))] + [{"method": "random", "scenes": "random", "seed": 9, "error": "x"}]
    (row,) = budget_rows(records)
    assert {b: round(e.value * e.count) for b, e in row["within"].items()} == {0: 1, 1: 1, 2: 2, 3: 2, 5: 3, 10: 3}
    assert all(e.count == 4 for e in row["within"].values())
    (short,) = budget_rows([record("random", True, pushes=1, seed=0, max_pushes=2)])
    assert list(short["within"]) == [0, 1, 2]  # an episode with 2 pushes says nothing of 3 or more


def test_make_table_reads_a_folder_of_records_and_refuses_an_empty_one(tmp_path):
    from aer.config import ConfigError
    from aer.evaluation.table import TableConfig, make_table

    (tmp_path / "eval").mkdir()
    with pytest.raises(ConfigError, match="no records in"):
        make_table(TableConfig(eval_dir=tmp_path / "eval", out_dir=tmp_path / "out"), "cmd")
    (tmp_path / "eval" / "none__random-12obj.jsonl").write_text("\n".join(json.dumps(record("none", i == 0, seed=i)) for i in range(3)) + "\n")
    count, written = make_table(TableConfig(eval_dir=tmp_path / "eval", out_dir=tmp_path / "out", figures=False), "python scripts/make_table.py")
    assert count == 3 and written == ["table1.md", "table1.csv"] and sorted(p.name for p in (tmp_path / "out").iterdir()) == written[::-1]
    assert "Made by `python scripts/make_table.py`" in (tmp_path / "out" / "table1.md").read_text()


def test_the_stall_section_counts_episodes_with_more_than_three_pushes_in_a_row_that_gain_under_a_point(tmp_path):
    records = [record("learned", False, pushes=6, push_gains=[0.2, 0.0, 0.009, -0.1, 0.005, 0.3]),  # 4 in a row
               record("learned", True, pushes=4, push_gains=[0.0, 0.0, 0.0, 0.5]),  # 3 in a row: within the bar
               record("learned", True, pushes=1, push_gains=[0.01]),  # 1 point exactly gains enough
               record("learned", True)]  # an older record: no push_gains, not counted
    assert [longest_stall(r) for r in records[:3]] == [4, 3, 0]
    (row,) = table1_rows(records)
    assert row["stalls"] == [4, 3, 0]
    write_table1([row], tmp_path / "t.md", tmp_path / "t.csv", "cmd")
    assert "| random, 12 objects | learned | 3 | 1 | 4 |" in (tmp_path / "t.md").read_text()
