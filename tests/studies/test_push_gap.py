"""The push-gap study (studies.push_gap) on hand-made records: the gap closed and how the shortfall spreads."""

import json

import pytest

from studies.push_gap.study import first_gains, report, shortfall


def write(path, gains, commit="abc1234"):
    path.write_text("\n".join(json.dumps({"scene_file": f"s{i}.json", "push_gains": g, "commit": commit}) for i, g in enumerate(gains)) + "\n")


def test_the_shortfall_is_measured_pile_by_pile(tmp_path):
    """10 piles: random gains 0.1, the lookahead 0.5; the learned push matches it on 8 and buries the target on 2."""
    write(tmp_path / "learned__x.jsonl", [[0.5]] * 8 + [[-0.1], [0.0, 0.3]])
    write(tmp_path / "lookahead__x.jsonl", [[0.5]] * 10)
    write(tmp_path / "random__x.jsonl", [[0.1]] * 9 + [[]])  # the last pile's random episode did not push
    (learned, commits), (lookahead, _), (random, _) = (first_gains(tmp_path / f"{m}__x.jsonl") for m in ("learned", "lookahead", "random"))
    assert commits == {"abc1234"} and len(random) == 9
    s = shortfall(learned, lookahead, random)
    assert s["scenes"] == 9 and s["matched"] == 8 and s["little"] == 1 and s["negative"] == 1
    assert s["closed"] == pytest.approx((3.9 / 9 - 0.1) / (0.5 - 0.1))  # learned's mean over the 9 piles: 3.9 / 9
    assert s["worst"] == 2 and s["worst_share"] == pytest.approx(1.0)  # one pile holds the whole shortfall
    assert s["worst_mean"]["learned"] == pytest.approx(0.2) and s["worst_mean"]["lookahead"] == 0.5  # piles 8 (-0.1) and 0 (0.5)
    assert "| 9 | 10.0 [10.0, 10.0] |" in report([(tmp_path, "x")], "cmd")
