"""The reward: the paper's table, the change bonus, and decoding a grasp from a step's reward."""

import itertools

import numpy as np
import pytest

from aer.episode.reward import (
    CHANGE_BONUS,
    GRASP_BONUS,
    MAX_PUSH_REWARD,
    MIN_GRASPED_REWARD,
    UNPLANNABLE_REWARD,
    grasped_from_reward,
    push_reward,
    visibility_reward,
)


def test_reward_table_matches_the_paper():
    gains = (-0.2, 0.0, 0.05, 0.1, 0.2, 0.3, 0.6)
    assert [visibility_reward(dv) for dv in gains] == [-0.1, 0.0, 0.1, 0.3, 0.3, 0.5, 0.5]
    assert (CHANGE_BONUS, GRASP_BONUS, UNPLANNABLE_REWARD) == (0.2, 1.0, 0.0)


def test_push_reward_adds_the_change_term_to_the_visibility_term():
    assert push_reward(0.2, True) == pytest.approx(0.5) and push_reward(0.2, False) == pytest.approx(0.3)
    assert push_reward(-0.1, False) == pytest.approx(-0.1) and push_reward(0.0, True) == pytest.approx(0.2)


def test_the_named_constants_give_the_same_floats_as_the_literal_table():
    """The constants replaced literals in the env: the same float operations, the same bits."""

    def literal(dv, changed):
        base = -0.1 if dv < 0 else 0.0 if dv == 0 else 0.1 if dv < 0.1 else 0.3 if dv < 0.3 else 0.5
        return base + (0.2 if changed else 0.0)

    gains = np.random.default_rng(0).uniform(-1, 1, 10_000).tolist() + [0.0, 0.1, 0.3, -0.0]
    for dv, changed in itertools.product(gains, (False, True)):
        assert push_reward(dv, changed) == literal(dv, changed)
        assert push_reward(dv, changed) + GRASP_BONUS == literal(dv, changed) + 1.0


def test_a_steps_reward_says_exactly_whether_its_grasp_succeeded():
    """Every sum a step can earn, stored as float32 and rounded as transitions.jsonl has it: grasped steps
    (at least -0.1 + 1.0 = 0.9, which ``reward >= 1`` missed) and the others (at most 0.5 + 0.2) apart."""
    terms = {visibility_reward(dv) for dv in (-0.5, 0.0, 0.05, 0.2, 0.5)}
    for term, changed in itertools.product(terms, (0.0, CHANGE_BONUS)):
        for grasped, bonus in ((False, 0.0), (True, GRASP_BONUS)):
            stored = round(float(np.float32(term + changed + bonus)), 4)
            assert grasped_from_reward(stored) == grasped, stored
    assert not grasped_from_reward(UNPLANNABLE_REWARD)
    assert MIN_GRASPED_REWARD == pytest.approx(0.9) and MAX_PUSH_REWARD == pytest.approx(0.7)
