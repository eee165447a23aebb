"""The place-chain report (studies.place_chain.study) on hand-made records."""

from aer.evaluation.lost_targets import place_loss
from studies.place_chain.study import chain_summary, write_report


def record(success, grasped, visibility, place_status=None, grasp_status="ok", reason="", **extra):
    return {"success": success, "grasp_success": grasped, "visibility_final_grasp": visibility, "place_status": place_status,
            "grasp_status": grasp_status, "end_reason": "", "failure_reason": reason, "commit": "abc1234", **extra}


def test_a_missed_place_is_named_by_how_it_missed_also_from_old_reason_texts():
    assert place_loss(record(False, True, 0.5, "placed_off_goal", goal_distance_m=0.01, goal_angle_deg=178.0)) == "placed turned > 135 deg"
    assert place_loss(record(False, True, 0.5, "placed_off_goal", reason="goal error 0.012 m, 91.7 deg")) == "placed tilted"
    assert place_loss(record(False, True, 0.5, "placed_off_goal", reason="goal error 0.146 m, 3.0 deg")) == "placed off the goal (> 2 cm)"
    assert place_loss(record(False, True, 0.5, "dropped")) == "dropped"
    in_doubt = record(False, True, 0.5, "placed_off_goal", goal_distance_m=0.01, goal_angle_deg=176.0, pose_appearance="ambiguous")
    assert place_loss(in_doubt) == "placed turned > 135 deg (estimate in doubt, undecided)"


def test_grasped_and_placed_targets_are_counted_per_verdict_of_the_grasp_time_estimate(tmp_path):
    import json

    rows = [record(True, True, 0.95, "ok", pose_appearance="resolved_by_turn"), record(True, True, 0.95, "ok", pose_appearance="resolved_by_turn"),
            record(False, True, 0.95, "placed_off_goal", goal_distance_m=0.0, goal_angle_deg=179.0, pose_appearance="ambiguous"),
            record(False, False, 0.3, None, "no_plan", pose_appearance="none")]
    folder = tmp_path / "after"
    folder.mkdir()
    (folder / "random.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    text = write_report([("after", folder, "python scripts/evaluate.py ...")], tmp_path / "place_chain.md")
    assert "| resolved_by_turn | 2 | 2 |" in text and "| ambiguous | 1 | 0 |" in text and "| none |" not in text


def test_rates_count_grasped_targets_and_visible_targets(tmp_path):
    records = [
        record(True, True, 0.95, "ok"), record(True, True, 0.5, "ok"), record(False, True, 0.92, "dropped"),
        record(False, False, 0.97, None, "no_seal"), record(False, False, 0.3, None, "no_plan"),
    ]
    s = chain_summary(records)
    assert (s["placed_of_grasped"].count, round(s["placed_of_grasped"].value, 3)) == (3, 0.667)
    assert (s["grasped_of_visible"].count, round(s["grasped_of_visible"].value, 3)) == (3, 0.667)
    assert s["place_losses"] == {"dropped": 1} and s["grasp_losses"] == {"no_seal": 1}
    folder = tmp_path / "after"
    folder.mkdir()
    (folder / "random.jsonl").write_text("\n".join(__import__("json").dumps(r) for r in records) + "\n")
    text = write_report([("after", folder, "python scripts/evaluate.py ...")], tmp_path / "place_chain.md")
    assert "2/3 = 66.7 %" in text and "NOT met" in text and "| dropped | 1 |" in text and "| no_seal | 1 |" in text


def test_two_sections_are_compared_pile_by_pile(tmp_path):
    """Before: piles 1-3 placed, 4 not; after: 2-4 placed, 1 not: the same 3/4 each, no difference, one
    pile placed only by each; a pile only one section ran does not count."""
    import json

    sections = []
    for name, placed, seeds in (("before", {1, 2, 3}, (1, 2, 3, 4)), ("after", {2, 3, 4}, (1, 2, 3, 4, 5))):
        folder = tmp_path / name
        folder.mkdir()
        rows = [record(s in placed, True, 0.95, "ok" if s in placed else "dropped", seed=s) for s in seeds]
        (folder / "random.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
        sections.append((name, folder, "python scripts/evaluate.py ..."))
    text = write_report(sections, tmp_path / "place_chain.md")
    assert "before 3/4, after 3/4; difference 0.0 pts" in text and "over 4 piles" in text
    assert "placed only after: 1 piles; only before: 1" in text


def test_records_that_name_their_target_class_are_counted_per_class(tmp_path):
    import json

    rows = [record(True, True, 0.95, "ok", target_model="019_pitcher_base"), record(False, True, 0.95, "dropped", target_model="019_pitcher_base"),
            record(False, False, 0.3, None, "no_plan", target_model="035_power_drill")]
    folder = tmp_path / "after"
    folder.mkdir()
    (folder / "random.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    text = write_report([("after", folder, "python scripts/evaluate.py ...")], tmp_path / "place_chain.md")
    assert "| 019_pitcher_base | 2 | 2 | 1/2 |" in text and "| 035_power_drill | 1 | 0 | 0/0 |" in text


def test_with_three_sections_the_last_is_paired_with_the_first_and_the_one_before_it(tmp_path):
    import json

    sections = []
    for name, placed in (("before", {1}), ("middle", {1, 2}), ("after", {1, 2, 3})):
        folder = tmp_path / name
        folder.mkdir()
        rows = [record(s in placed, True, 0.95, "ok" if s in placed else "dropped", seed=s) for s in (1, 2, 3)]
        (folder / "random.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
        sections.append((name, folder, "python scripts/evaluate.py ..."))
    text = write_report(sections, tmp_path / "place_chain.md")
    assert "## after vs before, paired" in text and "placed only after: 2 piles; only before: 0" in text
    assert "## after vs middle, paired" in text and "placed only after: 1 piles; only middle: 0" in text
