"""aer.seeds: the registered seed ranges never overlap, and the defaults that draw scenes use them."""

import itertools

import pytest

from aer import seeds


def test_no_two_ranges_overlap():
    for a, b in itertools.combinations(seeds.ALL, 2):
        assert a.stop <= b.first or b.stop <= a.first, f"{a.name} {a} overlaps {b.name} {b}"


def test_every_seed_belongs_to_exactly_its_range():
    assert seeds.range_of(59) is seeds.TABLE1
    assert seeds.range_of(100_002) is seeds.CHALLENGING
    assert seeds.range_of(200_000) is seeds.TRAINING
    assert seeds.range_of(300_159) is seeds.VALIDATION
    assert seeds.range_of(600_000) is seeds.PUSH_DATA and seeds.range_of(700_000) is seeds.CEILING
    assert seeds.range_of(800_000) is seeds.OCCLUDED and seeds.range_of(1_000_000) is seeds.DECISIVE
    with pytest.raises(ValueError, match="no registered range"):
        seeds.range_of(1_100_000)


def test_decision_seeds_differ_by_pile_and_decision_and_repeat():
    drawn = {seeds.decision_seed(pile, d) for pile in (600_000, 600_001) for d in range(5)}
    assert len(drawn) == 10 and all(0 <= s < 2**31 for s in drawn)
    assert seeds.decision_seed(600_000, 3) == seeds.decision_seed(600_000, 3)


def test_worker_slices_are_disjoint_and_inside_their_range():
    parts = [seeds.TRAINING.slice(i, 8) for i in range(8)]
    for a, b in itertools.pairwise(parts):
        assert a.stop <= b.first
    assert parts[0].first == seeds.TRAINING.first and parts[-1].stop <= seeds.TRAINING.stop
    with pytest.raises(ValueError, match="leave the validation range"):
        seeds.VALIDATION.seeds(10, offset=seeds.VALIDATION.count - 5)


def test_the_demo_shows_a_validation_pile_not_a_test_one():
    from aer.evaluation.demo import DemoConfig
    from aer_tasks.scene_file import load_scene

    scene = load_scene(DemoConfig().scene_file)
    assert seeds.range_of(scene.seed).role == "validation"
