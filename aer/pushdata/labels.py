"""Labels from stored pushes: every executed push relabelled for every object as the target.

For a push tried from decision point d and an object t seen there, the example is (d, t, a_t, r_t):

- ``a_t``: the same physical push (direction, start cell) as an action index in t's ROI (the ROI is
  centred on the target, so the index shifts by the two ROIs' offset); a push that starts outside t's
  ROI cannot be expressed in t's action space and labels nothing for t;
- ``r_t``: the env's reward with t as the target (``aer.episode.reward``): the visibility term of t's
  gain, the change bonus from the heightmap change in t's ROI, and the grasp term.

The grasp term: the episode's own target is grasped for real after the push the episode continues
from (the env's rule), and that outcome is its term. No other (push, target) pair was grasped: its term
is ``GRASP_BONUS`` times the grasp success probability at its visibility after the push, from a
logistic :class:`GraspCurve` fitted to the real attempts (an expected reward: the Q-target's expectation
is unchanged). ``grasp_term='none'`` drops the term everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from aer.episode.branching import visibilities
from aer.episode.reward import GRASP_BONUS, UNPLANNABLE_REWARD, push_reward
from aer.geometry import ROI, decode_action, encode_action
from aer.pushdata.store import PileRecord
from aer_tasks.objects import NON_TARGET_MODEL_IDS

GraspTerm = Literal["curve", "none"]


@dataclass(frozen=True)
class GraspCurve:
    """P(grasp holds | target visibility v) = sigmoid(intercept + slope * v); 0 at v == 0 (out of sight)."""

    intercept: float
    slope: float
    attempts: int
    """Real grasp attempts it was fitted to."""

    def __call__(self, visibility: np.ndarray) -> np.ndarray:
        """(K,) visibilities in [0, 1] -> (K,) success probabilities."""
        v = np.asarray(visibility, np.float64)
        return np.where(v > 0, 1.0 / (1.0 + np.exp(-(self.intercept + self.slope * v))), 0.0)

    @classmethod
    def fit(cls, visibility: np.ndarray, success: np.ndarray, ridge: float = 1e-3, iterations: int = 50) -> GraspCurve:
        """Maximum-likelihood logistic fit (Newton's method, a small ridge so that separable data stays
        finite) of ``success`` (K,) bool on ``visibility`` (K,)."""
        x = np.stack([np.ones(len(visibility)), np.asarray(visibility, np.float64)], 1)
        y = np.asarray(success, np.float64)
        if len(y) < 2 or y.min() == y.max():
            raise ValueError(f"a grasp curve needs successes and failures among its attempts (got {int(y.sum())} of {len(y)})")
        w = np.zeros(2)
        for _ in range(iterations):
            p = 1.0 / (1.0 + np.exp(-x @ w))
            gradient = x.T @ (p - y) + ridge * w
            hessian = (x * (p * (1 - p))[:, None]).T @ x + ridge * np.eye(2)
            w -= np.linalg.solve(hessian, gradient)
        return cls(float(w[0]), float(w[1]), int(len(y)))


def action_in_roi(action: int, own_origin: np.ndarray, other_origin: np.ndarray) -> int | None:
    """Flat action ``action`` of the ROI at ``own_origin`` (row, col) as an action of the ROI at
    ``other_origin``, or None when its start cell lies outside that ROI (or the object is out of sight)."""
    if other_origin[0] < 0:
        return None
    direction, row, col = decode_action(int(action))
    row, col = int(row) + int(own_origin[0]) - int(other_origin[0]), int(col) + int(own_origin[1]) - int(other_origin[1])
    if not (0 <= row < ROI and 0 <= col < ROI):
        return None
    return int(encode_action(direction, row, col))


def grasp_attempts(record: PileRecord) -> tuple[np.ndarray, np.ndarray]:
    """The pile's real grasp attempts: (K,) own-target visibility after the push, (K,) bool held."""
    a = record.arrays
    tried = a["push_grasp"] != ""
    target = int(record.meta["scene"]["target_index"])
    after = visibilities(a["push_visible"][tried, target], a["push_alone"][tried, target])
    return after, a["push_grasp"][tried] == "ok"


def pile_examples(record: PileRecord, change_cells: int, grasp_term: GraspTerm, curve: GraspCurve | None) -> dict[str, np.ndarray]:
    """Every example of one pile as arrays of length E: ``decision``, ``push``, ``target``, ``action``,
    ``reward`` (float32), ``own`` (bool: t is the episode's target), ``grasp_tried`` (bool), ``executed``
    (bool: the planner found a plan and the push ran), and the
    ``visibility_before``/``visibility_after`` and ``changed_cells`` of t, and ``moved`` (bool: the push ran and
    changed at least ``change_cells`` height cells in t's ROI, the env's test of a push that moved something).

    Objects that are never targets (the wood blocks, ``NON_TARGET_MODEL_IDS``) label nothing; unplannable
    pushes label only the episode's own target (reward ``UNPLANNABLE_REWARD``: nothing moved)."""
    if grasp_term == "curve" and curve is None:
        raise ValueError("grasp_term='curve' needs a GraspCurve (GraspCurve.fit on the dataset's attempts)")
    a, target = record.arrays, int(record.meta["scene"]["target_index"])
    eligible = [t for t, model in enumerate(record.meta["scene"]["objects"]) if model["model_id"] not in NON_TARGET_MODEL_IDS]
    rows: list[tuple] = []
    executed = record.executed
    for p in range(record.num_pushes):
        d = int(a["push_decision"][p])
        origins = a["decision_windows"][d]
        before = visibilities(a["decision_visible"][d], a["decision_alone"][d])
        after = visibilities(a["push_visible"][p], a["push_alone"][p])
        tried = a["push_grasp"][p] != ""
        for t in eligible if executed[p] else [target]:
            action = action_in_roi(a["push_action"][p], origins[target], origins[t])
            if action is None:
                continue
            moved = bool(executed[p] and a["push_changed_cells"][p, t] >= change_cells)
            if not executed[p]:
                reward = UNPLANNABLE_REWARD
            else:
                reward = push_reward(after[t] - before[t], moved)
                if grasp_term == "curve":
                    reward += GRASP_BONUS * (float(a["push_grasp"][p] == "ok") if (t == target and tried) else float(curve(after[t : t + 1])[0]))
            rows.append((d, p, t, action, reward, t == target, tried and t == target, bool(executed[p]), before[t], after[t],
                         int(a["push_changed_cells"][p, t]), moved))
    names = ("decision", "push", "target", "action", "reward", "own", "grasp_tried", "executed", "visibility_before", "visibility_after",
             "changed_cells", "moved")
    dtypes = (np.int32, np.int32, np.int16, np.int64, np.float32, bool, bool, bool, np.float32, np.float32, np.int32, bool)
    columns = list(zip(*rows)) if rows else [[] for _ in names]
    return {name: np.asarray(column, dtype) for name, column, dtype in zip(names, columns, dtypes)}
