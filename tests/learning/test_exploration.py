"""The exploration schedule and mix (aer.learning.exploration) on synthetic observations."""

import pytest
import torch
from tensordict import TensorDict

from aer.geometry import NUM_DIRECTIONS, ROI
from aer.learning.exploration import ExplorationConfig, MixedExploration, epsilon


def test_epsilon_falls_linearly_then_stays():
    config = ExplorationConfig(eps_start=1.0, eps_end=0.1, anneal_transitions=10)
    assert [epsilon(config, n) for n in (0, 5, 10, 50)] == pytest.approx([1.0, 0.55, 0.1, 0.1])


def test_exploring_steps_take_only_valid_pushes_and_greedy_steps_keep_the_action():
    mask = torch.zeros(NUM_DIRECTIONS * ROI * ROI, dtype=torch.bool)
    mask[[7, 123_456]] = True

    def observation():
        return TensorDict({"action": torch.tensor(3), "action_mask": mask, "height": torch.zeros(1, ROI, ROI),
                           "target_mask": torch.zeros(1, ROI, ROI)}, [])

    always = MixedExploration(ExplorationConfig(eps_start=1.0, eps_end=1.0, heuristic_fraction=0.5), seed=0)
    assert {int(always(observation())["action"]) for _ in range(20)} <= {7, 123_456}
    never = MixedExploration(ExplorationConfig(eps_start=0.0, eps_end=0.0), seed=0)
    assert int(never(observation())["action"]) == 3
