"""The paper's claims judged on hand-made records (aer.evaluation.claims): verdicts from paired intervals, and the
paper's numbers beside ours."""

import pytest

from aer.evaluation.claims import SUCCESS, TIME, claims_section, verdict
from aer.evaluation.stats import Estimate


def record(method, seed, success, pushes=1, v0=0.1, v1=0.5, t=20.0, scenes="occluded"):
    return {"method": method, "seed": seed, "success": success, "grasp_success": success, "pushes": pushes, "visibility_start": v0,
            "visibility_final_grasp": v1, "sim_time_s": t, "scenes": scenes, "num_objects": 12}


def test_a_verdict_holds_only_when_the_whole_interval_is_on_the_better_side():
    assert verdict(Estimate(0.2, 0.05, 0.3, 40), SUCCESS.better) == "holds"
    assert verdict(Estimate(0.06, -0.015, 0.14, 100), SUCCESS.better) == "not shown"
    assert verdict(Estimate(-0.2, -0.3, -0.1, 40), SUCCESS.better) == "reversed"
    assert verdict(Estimate(-3.6, -6.0, -1.1, 84), TIME.better) == "holds"  # less robot time is better
    assert verdict(Estimate(float("nan"), float("nan"), float("nan"), 0), SUCCESS.better) == "not shown"


def test_the_section_judges_each_claim_per_setting_and_puts_the_papers_numbers_beside_ours():
    """30 occluded piles: none places none, random 10 of them, learned all with more exposed and one push fewer;
    on 30 random piles all three place every target, so success shows nothing there."""
    records = []
    for seed in range(30):
        records += [record("none", seed, False, pushes=0, v1=0.1), record("random", seed, seed < 10, pushes=2, v1=0.4 + 0.001 * seed),
                    record("learned", seed, True, pushes=1, v1=0.8 - 0.001 * seed, t=18.0 + 0.1 * (seed % 3))]
        records += [record(m, 100 + seed, True, pushes=0 if m == "none" else 1, v1=0.9, t=15.0 + (m != "none") + 0.1 * (seed % 2),
                           scenes="random") for m in ("none", "random", "learned")]
    text = "\n".join(claims_section(records))
    pushing, learned = text.split("### Learned pushes beat random ones")
    assert "| occluded | random | 33.3 pts" in pushing and "(n=30, McNemar p 0.002): holds" in pushing
    assert "By success: holds on occluded (random, 30 scenes), occluded (learned, 30 scenes); not shown on random, 12 objects (random, 30" in pushing
    row = next(line for line in learned.splitlines() if line.startswith("| occluded | learned"))
    assert "66.7 pts" in row and row.count(": holds") == 5  # success, gain per push, visibility, pushes, and time
    assert "-1.9 s [-2.0, -1.8] (n=10)" in row  # robot time on the 10 piles both placed
    assert "| random, 12 objects | success | 23.1 % | 30.7 % | +7.6 pts | 100.0 % [88.6, 100.0] | 100.0 % [88.6, 100.0] | 0.0 pts" in text
    assert "| random, 12 objects | robot time, s |  |  | +11.3 s | 15.1 s [" in text
    assert "| challenging | success | 0.0 % | 16.7 % | +16.7 pts | not run | not run | not run |" in text


@pytest.mark.parametrize("baseline", ["none", "random"])
def test_no_section_rows_without_the_baseline(baseline):
    records = [record(m, s, True) for s in range(3) for m in ("learned", "random", "none") if m != baseline]
    text = "\n".join(claims_section(records))
    assert ("### Pushing helps" in text) == (baseline != "none") and ("### Learned pushes" in text) == (baseline != "random")
