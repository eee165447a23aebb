"""studies.table1_replay: a replayed record matches its Table 1 record on every field but the wall-clock ones."""

import json

from studies.table1_replay.study import compare, report


def record(**changes) -> dict:
    base = {"episode": 0, "scene_file": "/x/occluded_00_seed800000.json", "scenes": "occ", "method": "random", "success": True,
            "goal_distance_m": 0.01, "planning_time_s": 3.0, "wall_time_s": 20.0, "commit": "9e3c580", "cpu": "AMD EPYC"}
    return {**base, **changes}


def test_wall_clock_fields_and_the_scene_folder_aside_a_replay_is_the_same_and_any_other_field_differs(tmp_path):
    table, out = tmp_path / "eval", tmp_path / "out"
    table.mkdir(), out.mkdir()
    (table / "random__occluded.jsonl").write_text(json.dumps(record()) + "\n" + json.dumps(record(scene_file="/y/occluded_01_seed800001.json")) + "\n")
    replayed = [record(scene_file="/tmp/occ/occluded_00_seed800000.json", planning_time_s=9.0, commit="bc37d26", scenes="occ2"),
                record(scene_file="/tmp/occ/occluded_01_seed800001.json", goal_distance_m=0.02)]
    (out / "random__occ.jsonl").write_text("".join(json.dumps(r) + "\n" for r in replayed))
    rows = compare(out, table)
    assert [r["same"] for r in rows] == [True, False]
    assert rows[1]["differ"] == {"goal_distance_m": (0.02, 0.01)}
    assert "1 of 2 replayed episodes equal" in report(rows, "cmd")


def test_random_piles_of_6_and_12_objects_with_one_seed_are_different_scenes(tmp_path):
    table, out = tmp_path / "eval", tmp_path / "out"
    table.mkdir(), out.mkdir()
    pile = {"method": "none", "seed": 3, "success": True}
    (table / "none__random-12obj.jsonl").write_text(json.dumps({**pile, "num_objects": 12}) + "\n")
    (table / "none__random-6obj.jsonl").write_text(json.dumps({**pile, "num_objects": 6, "success": False}) + "\n")
    (out / "none__random-12obj.jsonl").write_text(json.dumps({**pile, "num_objects": 12}) + "\n")
    assert [r["same"] for r in compare(out, table)] == [True]
