"""The reward of one exploration step, exactly the paper's: named constants and the functions built on them.

With the visibility gain ``dv`` of an executed push (fraction of the target's pixels, in [-1, 1]):
``dv < 0 -> -0.1``; ``0 < dv < 0.1 -> +0.1``; ``0.1 <= dv < 0.3 -> +0.3``; ``dv >= 0.3 -> +0.5``;
``dv == 0 -> 0`` (the paper leaves it open: no change earns nothing); plus :data:`CHANGE_BONUS` if the
heightmap changed beyond the threshold (``EpisodeConfig.change_cells``); plus :data:`GRASP_BONUS` if the
grasp tried after the push succeeds. An unplannable push earns :data:`UNPLANNABLE_REWARD`.
"""

from __future__ import annotations

VISIBILITY_LOSS_REWARD = -0.1
"""Reward of a push that lowered the target's visibility (dv < 0)."""
NO_GAIN_REWARD = 0.0
"""Reward of a push that left the visibility exactly as it was (dv == 0)."""
VISIBILITY_GAIN_STEPS = ((0.1, 0.1), (0.3, 0.3))
"""(upper bound of dv, reward) for the small gains, in increasing order: 0 < dv < 0.1 earns 0.1, then
0.1 <= dv < 0.3 earns 0.3."""
LARGE_GAIN_REWARD = 0.5
"""Reward of a gain at or above the last bound of :data:`VISIBILITY_GAIN_STEPS` (dv >= 0.3)."""
CHANGE_BONUS = 0.2
"""Added when the push changed the heightmap beyond the threshold."""
GRASP_BONUS = 1.0
"""Added when the grasp tried after the push holds the target."""
UNPLANNABLE_REWARD = 0.0
"""Reward of an unplannable push (the arm never moved; no grasp is tried)."""

MAX_PUSH_REWARD = LARGE_GAIN_REWARD + CHANGE_BONUS
"""The most a step earns without a grasp (0.7)."""
MIN_GRASPED_REWARD = VISIBILITY_LOSS_REWARD + GRASP_BONUS
"""The least a step that ends in a grasp earns (0.9): above :data:`MAX_PUSH_REWARD`, so a step's reward
alone says whether its grasp succeeded (:func:`grasped_from_reward`)."""


def visibility_reward(dv: float) -> float:
    """The paper's reward for a visibility gain ``dv`` (see the module docstring; dv == 0 earns 0)."""
    if dv < 0:
        return VISIBILITY_LOSS_REWARD
    if dv == 0:
        return NO_GAIN_REWARD
    for bound, reward in VISIBILITY_GAIN_STEPS:
        if dv < bound:
            return reward
    return LARGE_GAIN_REWARD


def push_reward(dv: float, changed: bool) -> float:
    """The visibility and change terms of one executed push (the grasp term is added apart):
    ``visibility_reward(dv)`` plus :data:`CHANGE_BONUS` if the heightmap ``changed``."""
    return visibility_reward(dv) + (CHANGE_BONUS if changed else 0.0)


def grasped_from_reward(reward: float) -> bool:
    """Whether a step with this ``reward`` ended in a successful grasp: exact, since every grasped step
    earns at least :data:`MIN_GRASPED_REWARD` (0.9) and every other step at most :data:`MAX_PUSH_REWARD`
    (0.7); the midpoint leaves room for float32 storage and rounding to 4 decimals."""
    return reward > (MAX_PUSH_REWARD + MIN_GRASPED_REWARD) / 2
