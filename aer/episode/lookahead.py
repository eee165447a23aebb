"""The lookahead push: try K valid pushes in the simulator from the current state, execute the best.

PRIVILEGED: it uses the simulator as a model of the world (saved state, exact restores), which a real
robot cannot; every table marks it so. It bounds what a push ranker could reach with K candidates and
is a teacher for the learned policy. Since the env restores exactly and seeds its planner per decision
(``AEReorientEnv.decision_seed``), the push it then executes is the branch it chose, bit for bit.

Candidates are drawn uniformly from the observation's valid pushes (the env's action mask, less the
pushes near unplannable ones); each is scored by the paper's push reward (visibility term and change
bonus, ``aer.episode.reward.push_reward``), ties broken by the visibility gain; unplannable candidates
and those whose physics faulted score below every other one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from aer.config import check
from aer.episode.branching import Brancher, BranchOutcome, valid_actions
from aer.episode.reward import push_reward


@dataclass(frozen=True)
class LookaheadConfig:
    """How many pushes the lookahead tries per decision."""

    candidates: int = 8
    """K: valid pushes drawn and tried from each decision point."""

    def __post_init__(self):
        check(self.candidates >= 1, "candidates", f"must be >= 1, got {self.candidates}")


@dataclass
class LookaheadCost:
    """What the lookahead spent in one episode (for the records: its cost per decision)."""

    decisions: int = 0
    branches: int = 0
    wall_s: float = 0.0
    """Wall time of saving, trying and restoring, seconds."""
    sim_time_s: float = 0.0
    """Simulated robot time of the tried pushes (none of it happens on the robot), seconds."""


class Lookahead:
    """The lookahead policy of one episode's env (an ``AEReorientEnv``, after its reset)."""

    def __init__(self, env, config: LookaheadConfig, rng: np.random.Generator):
        self.env, self.config, self.rng = env, config, rng
        self.brancher = Brancher(env.task, env.config, perceiver=env.perceiver)
        self.cost = LookaheadCost()

    def __call__(self, action_mask) -> int:
        """The best of K valid pushes of ``action_mask`` ((16 * 224 * 224,) bool, the observation's),
        tried from the current state; the env is left in that state."""
        start = time.perf_counter()
        point = self.brancher.save(self.env.decision_seed())
        candidates = valid_actions(point, self.config.candidates, self.rng, mask=np.asarray(action_mask))
        outcomes = self.brancher.branch(point, candidates)
        self.cost.decisions += 1
        self.cost.branches += len(outcomes)
        self.cost.sim_time_s += sum(o.push.sim_time_s for o in outcomes)
        self.cost.wall_s += time.perf_counter() - start
        return max(outcomes, key=lambda o: score(o, self.env.config.change_cells)).action


def score(outcome: BranchOutcome, change_cells: int) -> tuple[float, float]:
    """(push reward, visibility gain) of a tried push; unplannable or faulted: below every other push."""
    if not outcome.push.swept or outcome.physics_fault:
        return (-np.inf, -np.inf)
    changed = bool(outcome.changed_cells[outcome.target_index] >= change_cells)
    return (push_reward(outcome.gain, changed), outcome.gain)
