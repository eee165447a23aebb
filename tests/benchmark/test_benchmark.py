"""The benchmark report: goals as ceilings (ms) and floors (ratios), what limits an unmet goal, and the
DenseNet baseline left out with a note when torchvision (an optional extra) is missing."""

import json

from aer.benchmark import stages
from aer.benchmark import suite as benchmark
from aer.benchmark.suite import BenchmarkConfig, run_benchmark, write_report
from aer.benchmark.timing import StageTiming, summarize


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


TIMED_SECTIONS = [(stages, name) for name in ("perception_stages", "primitive_stages", "policy_stages", "learning_stages",
                                            "collection_stages", "transition_stages")] + [(benchmark, "branching_stages"), (benchmark, "cluster_stages")]
"""Every function run_benchmark times a section with (module, name): a test that stubs them all times nothing."""


def stub_timed_sections(monkeypatch, stub) -> None:
    """Replace every timed section's function by ``stub``."""
    for module, name in TIMED_SECTIONS:
        monkeypatch.setattr(module, name, stub)


def test_without_torchvision_the_decision_rows_leave_the_densenet_out(monkeypatch):
    def no_densenet():
        raise AssertionError("the DenseNet baseline was built without torchvision")

    monkeypatch.setattr(stages, "torchvision_available", lambda: False)
    monkeypatch.setattr(stages, "VPGDenseNetFCN", no_densenet)
    monkeypatch.setattr(stages, "time_stage", lambda name, fn, runs, goal_ms=None: StageTiming(name, 1.0, 1.0, 1.0, runs, goal_ms))  # not timed here
    rows = stages.policy_stages(repeats=3)
    assert [row.name for row in rows] == ["decision: our FCN, 16 rotated passes (default)", "decision: our FCN, 16 output channels"]


def test_without_torchvision_the_report_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setattr(benchmark, "torchvision_available", lambda: False)
    stub_timed_sections(monkeypatch, lambda *args, **kwargs: [])  # nothing timed: only the report is under test
    monkeypatch.setattr(stages, "transition_stages", lambda *args: ([], {"rss_after_transitions_mib": 1000.0}))
    run_benchmark(BenchmarkConfig(out=tmp_path / "bench.md"), "python scripts/benchmark.py")
    assert "- VPG-style DenseNet-121 baseline: skipped: torchvision is not installed (pip install -e .[benchmark])" in (tmp_path / "bench.md").read_text()


def test_sections_times_only_those_and_keeps_the_other_rows_from_the_previous_report(tmp_path, monkeypatch):
    out = tmp_path / "bench.md"
    old = {benchmark.SECTIONS["perception"]: [StageTiming("perceive", 15.0, 14.0, 16.0, 30, 20.0)],
           benchmark.SECTIONS["primitives"]: [StageTiming("push: simulated robot time", 16700.0, 16700.0, 16700.0, 10)]}
    write_report(old, out, "python scripts/benchmark.py", notes={"rss_mib": 1224.4})
    stub_timed_sections(monkeypatch, lambda *args, **kwargs: (_ for _ in ()).throw(AssertionError("timed a section not asked for")))
    new = StageTiming("push: simulated robot time", 5000.0, 5000.0, 5000.0, 10, 6000.0)
    monkeypatch.setattr(stages, "primitive_stages", lambda repeats: [new])
    run_benchmark(BenchmarkConfig(out=out, sections=("primitives",)), "python scripts/benchmark.py --sections primitives")
    text = out.read_text()
    assert "| perceive | 15.0 | 14.0-16.0 | 30 | 20 | met |" in text and "- rss_mib: 1224" in text
    assert "| push: simulated robot time | 5000.0 | 5000.0-5000.0 | 10 | 6000 | met |" in text and "16700" not in text
    assert "(the primitives section(s); the others are kept from the report before it)" in text
    assert text.index("Perception") < text.index("Primitives")
