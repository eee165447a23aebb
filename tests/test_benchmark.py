"""The benchmark report: goals as ceilings (ms) and floors (ratios), and what limits an unmet goal."""

import json

from aer.diagnostics.benchmark import StageTiming, summarize, write_report


def test_report_lists_unmet_goals_with_their_limits(tmp_path):
    fast = summarize("perceive", [12.0, 14.0, 16.0], goal_ms=20.0)
    slow = StageTiming("transition", 1956.6, 1956.6, 1956.6, 40, 1000.0, limit="push and grasp take 80 %")
    speedup = StageTiming("speed-up 2 workers / 1", 1.59, 1.59, 1.59, 1, 1.6, higher_is_better=True, limit="cores shared")
    ratio = StageTiming("ratio DenseNet / ours", 98.0, 98.0, 98.0, 1, 20.0, higher_is_better=True)
    assert [s.verdict for s in (fast, slow, speedup, ratio)] == ["met", "NOT met", "NOT met", "met"]
    assert fast.median_ms == 14.0 and (fast.p25_ms, fast.p75_ms) == (13.0, 15.0)

    out = tmp_path / "bench.md"
    write_report({"A": [fast, slow], "B": [speedup, ratio]}, out, "python scripts/benchmark.py", notes={"rss_mib": 1224.4})
    text = out.read_text()
    unmet = text.split("## Goals not met, and what limits them")[1].split("##")[0]
    assert "**transition**: push and grasp take 80 %" in unmet and "**speed-up 2 workers / 1**: cores shared" in unmet
    assert "perceive" not in unmet and "ratio DenseNet" not in unmet
    assert "- rss_mib: 1224" in text
    assert "| speed-up 2 workers / 1 | 1.59 | 1.59-1.59 | 1 | 1.6 | NOT met |" in text  # a ratio keeps its hundredths
    data = json.loads(out.with_suffix(".json").read_text())
    assert [row["verdict"] for row in data["B"]] == ["NOT met", "met"] and data["A"][1]["limit"] == "push and grasp take 80 %"
