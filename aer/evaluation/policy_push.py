"""Which push does a policy pick from a start state, and what does it gain beside random pushes there?

For each pile of a push dataset (by default the validation data, ``configs/collect_val.yaml``: 16 valid
pushes drawn uniformly and tried from each occluded start state), the start state is rebuilt exactly
(the pile from its scene file, the stored state restored), the policy picks one push from the env's
observation there, and the push is tried from that state as the collector tried the random ones (the
branching push, no grasp). After a refused push (no plan) the pushes starting within
``EpisodeConfig.unplannable_radius_m`` of it are masked out in every direction (an episode keeps the other
directions when only the push segment had no plan) and the policy picks again, at most ``MAX_PICKS`` times. The policy's gain is paired with the mean and the best of the
pile's recorded random pushes. This is a push choice measured on validation states: it chooses between
models without running whole episodes. Writes ``<out>.json`` (per pile) and ``<out>.md``. Entry point:
``scripts/policy_push.py``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from aer.config import check
from aer.pushdata.dataset import PushDataset

MAX_PICKS = 5
"""Picks per pile at most (each after the previous one was refused)."""


@dataclass(frozen=True)
class PolicyPushConfig:
    """Which policy, on which start states, and where the report goes."""

    policy: Literal["learned", "heuristic"] = "learned"
    model: Path = Path("results/learned/model.pt")
    """With ``policy: learned``: the FCN (``model.pt`` or a run folder)."""
    dataset: Path = Path("data/push_data_val")
    """A push dataset whose piles' first decision points are the start states (with their random pushes)."""
    piles: int = 0
    """Piles to use, in seed order (0: all)."""
    out: Path = Path("results/learned/validation_pushes")
    """Report path without suffix (``<out>.json``, ``<out>.md``)."""

    def __post_init__(self):
        check(self.policy in ("learned", "heuristic"), "policy", f"must be 'learned' or 'heuristic', got {self.policy!r}")
        check(self.piles >= 0, "piles", f"must be >= 0, got {self.piles}")


def pick(policy, point, mask: np.ndarray) -> int:
    """The policy's push at decision point ``point`` among the flat valid pushes ``mask`` (16 * 224 * 224,)."""
    window, maps = point.perception.window, point.perception.maps
    height = torch.from_numpy(np.ascontiguousarray(window.crop(maps.height), np.float32))[None]
    target = torch.from_numpy(np.ascontiguousarray(window.crop(point.perception.target_mask), np.float32))[None]
    return policy(height, target, torch.from_numpy(mask))


def pile_push(env, record, seed: int, policy) -> dict:
    """One pile: rebuild its start in ``env``, let ``policy`` pick (again after a refusal), try the push."""
    from aer.episode.action_mask import without_pushes_near
    from aer.episode.branching import Brancher, visibilities
    from aer_tasks.physx_state import restore_state

    env.task.reset(options={"scene": record.meta["scene"]})
    restore_state(env.task, record.state_dict(record.arrays["decision_state"][0]))
    brancher = Brancher(env.task, env.config, perceiver=env.perceiver)
    point = brancher.save(int(record.arrays["decision_seed"][0]))
    valid, refused = point.perception.action_mask, []
    while True:
        mask = without_pushes_near(valid, point.perception.window, refused, env.config.unplannable_radius_m).reshape(-1)
        if not mask.any():
            break
        action = pick(policy, point, mask)
        outcome = brancher.try_push(point, action)
        refused.append((None, outcome.push.start_xy))  # every direction, whatever part had no plan
        if outcome.push.swept or len(refused) == MAX_PICKS:
            break
    ran = record.executed & (record.arrays["push_decision"] == 0)
    target = int(record.meta["scene"]["target_index"])
    before = float(visibilities(record.arrays["decision_visible"][0], record.arrays["decision_alone"][0])[target])
    random_gains = visibilities(record.arrays["push_visible"][ran], record.arrays["push_alone"][ran])[:, target] - before
    return {"seed": seed, "start_visibility": before, "same_start": abs(point.visibility - before) < 1e-6,
            "action": int(action), "executed": bool(outcome.push.swept), "picks": len(refused),
            "gain": float(outcome.gain) if outcome.push.swept else 0.0, "random_gains": [float(g) for g in random_gains]}


def make_policy(config: PolicyPushConfig):
    """``(height, target_mask, action_mask) -> action`` of ``config.policy`` (the heuristic's ties drawn by seed 0)."""
    from aer.learning.policies import heuristic_push, learned_push

    if config.policy == "learned":
        from aer.learning.model_io import load_model

        net = load_model(config.model)
        return lambda h, t, m: learned_push(net, h, t, m)
    rng = np.random.default_rng(0)
    return lambda h, t, m: heuristic_push(h, t, m, rng)


def run(config: PolicyPushConfig, progress: bool = True, policy=None) -> list[dict]:
    """Every pile of ``config.dataset`` (or the first ``piles``): :func:`pile_push` with one env; ``policy``
    (``(height, target_mask, action_mask) -> action``) replaces ``config.policy`` when given."""
    from tqdm import tqdm

    from aer.episode.env import AEReorientEnv

    dataset = PushDataset(config.dataset)
    episode = dataset.episode
    policy = policy or make_policy(config)
    seeds = [s for s in sorted(dataset.piles) if dataset.piles[s].num_decisions][: config.piles or None]
    env = AEReorientEnv(episode, seed=seeds[0])
    rows = [pile_push(env, dataset.piles[s], s, policy) for s in tqdm(seeds, desc="piles", disable=not progress)]
    env.close()
    return rows


def summary(rows: list[dict]) -> dict:
    """Means over piles (visibility points) and the paired differences with Student-t 95 % intervals."""
    from aer.evaluation.stats import mean_interval

    have = [r for r in rows if r["random_gains"]]
    policy = np.array([100 * r["gain"] for r in have])
    mean = np.array([100 * np.mean(r["random_gains"]) for r in have])
    best = np.array([100 * np.max(r["random_gains"]) for r in have])
    interval = lambda v: list(dataclasses.astuple(mean_interval(v)))  # noqa: E731  (mean, low, high, count)
    return {"piles": len(have), "policy_gain_pts": interval(policy), "random_mean_gain_pts": interval(mean),
            "random_best_gain_pts": interval(best), "policy_minus_random_mean_pts": interval(policy - mean),
            "refused_first_pick": sum(r["picks"] > 1 for r in have), "not_executed": sum(not r["executed"] for r in have),
            "same_start": all(r["same_start"] for r in have)}


def write_report(config: PolicyPushConfig, rows: list[dict], command: str) -> str:
    """``<out>.json`` (the rows and the summary) and ``<out>.md``; returns the markdown."""
    s = summary(rows)
    fmt = lambda m: f"{m[0]:.1f} pts [{m[1]:.1f}, {m[2]:.1f}]"  # noqa: E731
    name = f"{config.policy}" + (f" ({config.model})" if config.policy == "learned" else "")
    text = "\n".join([
        f"# The push {name} picks from each start state, beside random pushes there", "",
        f"Made by `{command}` on the first decision point of {s['piles']} piles of `{config.dataset}` "
        f"(start states rebuilt exactly: {s['same_start']}). Gains are the target's visibility gain of one push, "
        "in points; intervals are Student-t 95 % over piles, the difference paired per pile.", "",
        "| Push | Mean gain |", "|---|---|",
        f"| {config.policy} | {fmt(s['policy_gain_pts'])} |",
        f"| random (mean of the pile's pushes) | {fmt(s['random_mean_gain_pts'])} |",
        f"| random (best of the pile's pushes) | {fmt(s['random_best_gain_pts'])} |", "",
        f"- {config.policy} minus the pile's mean random push, paired over {s['piles']} piles: {fmt(s['policy_minus_random_mean_pts'])}.",
        f"- The first pick was refused by the planner on {s['refused_first_pick']} piles; no push ran on {s['not_executed']}.", "",
    ])
    out = Path(config.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_name(out.name + ".json").write_text(json.dumps({"command": command, "summary": s, "piles": rows}, indent=1) + "\n")
    out.with_name(out.name + ".md").write_text(text)
    return text
