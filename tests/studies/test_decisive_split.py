"""studies.decisive_split: success within a push budget from one evaluation per method, on hand-made records."""

import json

from aer.evaluation.report import placed_within
from studies.decisive_split.study import report


def write(folder, method, rows):
    (folder / f"{method}__scenes.jsonl").write_text("\n".join(json.dumps({"scene_file": f"/x/s{i}.json", **r}) for i, r in enumerate(rows)) + "\n")


def test_success_within_a_budget_counts_the_pushes_it_took_and_pairs_the_methods(tmp_path):
    assert placed_within({"success": True, "pushes": 2}, 2) and not placed_within({"success": True, "pushes": 3}, 2)
    assert not placed_within({"success": False, "pushes": 0}, 10) and not placed_within({"error": "crashed"}, 10)
    write(tmp_path, "random", [{"success": True, "pushes": 3}, {"success": False, "pushes": 10}, {"success": True, "pushes": 1}])
    write(tmp_path, "lookahead", [{"success": True, "pushes": 1}, {"success": True, "pushes": 2}, {"success": True, "pushes": 1}])
    write(tmp_path, "learned", [{"success": True, "pushes": 2}, {"success": False, "pushes": 2}, {"success": True, "pushes": 1}])
    text = report(tmp_path, "scenes", "python -m studies.decisive_split X")
    assert "(3 scenes every method ran)" in text
    assert text.index("| random |") < text.index("| learned |") < text.index("| lookahead |")
    assert text.index("Learned minus random") < text.index("Lookahead minus random")
    assert "- within 1: 0.0 pts" in text and "only learned 0, only random 0" in text
    assert "| random | 0.0 % [0.0, 56.2] | 33.3 % [6.1, 79.2] | 33.3 % [6.1, 79.2] | 66.7 % [20.8, 93.9] |" in text
    assert "- within 2: 66.7 pts" in text and "only lookahead 2, only random 0" in text
