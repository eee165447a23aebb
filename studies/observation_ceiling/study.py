"""How well can any policy that sees the heightmap rank pushes? The same pushes from states it cannot tell apart.

For each validation pile (the start states of ``data/push_data_val``, ``configs/collect_val.yaml``), the
start is saved, ``pushes`` valid pushes are drawn, and each is tried from an exact restore. Then, per
perturbation size, every object is nudged (a random horizontal shift of ``shift_m`` and a turn of
``turn_deg`` about the vertical), the pile settles, the nudged state is saved as a decision point of its own,
and the same pushes are tried from it. A nudge of half a millimetre moves nothing a 2 mm heightmap cell
resolves, so the within-state Spearman between a push's gains in the two states bounds what any function
of the observation can reach on this ranking (the learned FCNs: 0.27-0.30; the ranking the acceptance
asks of the policy needs more). The record of each state also says how far its nudged heightmap is from
the start's, so the bound's premise is checked, not assumed.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aer import seeds
from aer.config import check


@dataclass(frozen=True)
class ObservationCeilingConfig:
    """One run of the study (``python -m studies.observation_ceiling``)."""

    first_seed: int = seeds.PUSH_VALIDATION_FIRST
    """First validation pile (the validation push data's start states)."""
    piles: int = 30
    pushes: int = 16
    """Valid pushes drawn per state, each tried from the start and from every nudged state."""
    nudges: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.0005, 0.25), (0.002, 1.0))
    """(shift, metres; turn, degrees) of each perturbation: none (the control: the settling alone), below a
    heightmap cell, and one cell."""
    out: Path = Path("studies/observation_ceiling/states.jsonl")

    def __post_init__(self):
        check(seeds.range_of(self.first_seed).role == "validation", "first_seed", "must be a validation pile (aer.seeds.VALIDATION)")
        check(self.piles >= 1 and self.pushes >= 3, "piles", "piles >= 1 and pushes >= 3")


def nudge(task, rng: np.random.Generator, shift_m: float, turn_deg: float, settle_steps: int = 100) -> None:
    """Shift every object of ``task`` horizontally by ``shift_m`` in a random direction, turn it by
    +-``turn_deg`` about the world vertical through its centre, then let the pile settle for ``settle_steps``
    physics steps (the robot holds still)."""
    from mani_skill.utils.structs.pose import Pose

    from aer_tasks.poses import pose_matrix, rotation_to_quat

    for obj in task.objects:
        raw = obj.pose.raw_pose[0].numpy().astype(np.float64)
        angle = rng.uniform(0, 2 * np.pi)
        yaw = np.deg2rad(turn_deg) * rng.choice([-1.0, 1.0])
        turn = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
        rotation = turn @ pose_matrix(raw[:3], raw[3:])[:3, :3]
        position = raw[:3] + shift_m * np.array([np.cos(angle), np.sin(angle), 0.0])
        obj.set_pose(Pose.create_from_pq(position[None], rotation_to_quat(rotation)[None]))
    for _ in range(settle_steps):
        task.scene.step()


def measure_state(env, config: ObservationCeilingConfig, seed: int) -> dict:
    """One pile's start: the drawn pushes' gains from the start and from each nudged state, and how far each
    nudged observation is from the start's."""
    from aer.episode.branching import Brancher, valid_actions

    start = time.perf_counter()
    env.set_seed(seed)
    if bool(env.reset()["done"]):
        return {"seed": seed, "skipped": env.state.end_reason}
    brancher = Brancher(env.task, env.config, perceiver=env.perceiver)
    point = brancher.save(env.decision_seed())
    rng = np.random.default_rng(seed)
    drawn = valid_actions(point, config.pushes, rng)
    record = {"seed": seed, "skipped": "", "start_visibility": point.visibility, "actions": drawn,
              "start": [_gain(brancher.try_push(point, a)) for a in drawn], "nudged": []}
    for shift_m, turn_deg in config.nudges:
        brancher.restore(point)
        nudge(env.task, rng, shift_m, turn_deg)
        twin = brancher.save(point.planner_seed)
        valid = twin.perception.action_mask.reshape(-1)
        window = point.perception.window
        same_window = twin.perception.window == window
        before, after = (window.crop(p.perception.maps.height) for p in (point, twin))
        record["nudged"].append({
            "shift_m": shift_m, "turn_deg": turn_deg, "visibility": twin.visibility, "same_window": bool(same_window),
            "height_diff_mm_mean": float(1000 * np.abs(after - before).mean()), "cells_over_2mm": float((np.abs(after - before) > 0.002).mean()),
            "gains": [_gain(brancher.try_push(twin, a)) if valid[a] else None for a in drawn],
        })
    record["wall_s"] = time.perf_counter() - start
    return record


def _gain(outcome) -> float | None:
    """The target's visibility gain of an executed push (None for one that was refused)."""
    return float(outcome.gain) if outcome.push.swept else None


def run(config: ObservationCeilingConfig, command: str) -> Path:
    """Measure the piles that have no record in ``out`` yet (one process, resumable), then write the report."""
    from tqdm import tqdm

    from aer.config import load_config
    from aer.episode.env import AEReorientEnv
    from aer.pushdata.collect import CollectConfig

    episode = load_config(CollectConfig, Path("configs/collect_val.yaml")).episode
    config.out.parent.mkdir(parents=True, exist_ok=True)
    done = {r["seed"] for r in _records(config.out)}
    todo = [s for s in range(config.first_seed, config.first_seed + config.piles) if s not in done]
    env = AEReorientEnv(episode, seed=config.first_seed)
    try:
        for seed in tqdm(todo, desc="states", unit="state"):
            record = measure_state(env, config, seed)
            with config.out.open("a") as f:
                f.write(json.dumps(record) + "\n")
    finally:
        env.close()
    return write_report(_records(config.out), config.out.with_name("report.md"), command, model=Path("results/learned/model.pt"))


def _records(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def fcn_ranking(records: list[dict], model: Path, validation: Path = Path("data/push_data_val")) -> tuple[float, float, int]:
    """Mean within-state Spearman (standard error, states) of ``model``'s Q against the gains from the start,
    on the same states and pushes: Q at each state's start observation, the validation push data's cached
    heightmaps of the same pile (the same start state: the same seed and episode config)."""
    import torch

    from aer.learning.model_io import load_model
    from aer.learning.pretrain import _spearman, _standard_error
    from aer.learning.push_groups import input_tensors
    from aer.pushdata.dataset import ObservationCache, PushDataset

    net, data = load_model(model).eval(), PushDataset(validation)
    cache = ObservationCache("runs/push_obs_cache", data.episode)
    rhos = []
    for r in (r for r in records if not r["skipped"]):
        pile = data.piles[r["seed"]]
        target = int(pile.meta["scene"]["target_index"])
        obs = cache.observation(pile, r["seed"], 0, target)
        executed = [(a, g) for a, g in zip(r["actions"], r["start"]) if g is not None]
        with torch.no_grad():
            q = net.q_at(*input_tensors(torch.cat([obs["height"], obs["target_mask"]])[None]), torch.tensor([[a for a, _ in executed]]))[0]
        rho = _spearman(q.numpy(), np.array([g for _, g in executed]))
        if np.isfinite(rho):
            rhos.append(rho)
    return float(np.mean(rhos)), _standard_error(rhos), len(rhos)


def write_report(records: list[dict], path: Path, command: str, model: Path | None = None) -> Path:
    """``report.md``: per nudge size, how far the nudged observation is, and the within-state Spearman of the
    pushes' gains between the start and the nudged state (the pushes executed in both); and, given a
    ``model``, its ranking of the same pushes (:func:`fcn_ranking`)."""
    from aer.learning.pretrain import _spearman, _standard_error

    kept = [r for r in records if not r["skipped"]]
    lines = ["# How well can a policy that sees the heightmap rank pushes?", "",
             f"Made by `{command}`: {len(kept)} validation start states (of {len(records)} piles), "
             f"{len(kept[0]['actions']) if kept else 0} drawn valid pushes each, every push tried from the start and from each nudged state "
             "(every object shifted and turned, the pile settled). What is measured: `studies/observation_ceiling/study.py`.", "",
             "| nudge | heightmap change in the ROI, mean | cells changed > 2 mm | same ROI | within-state Spearman, start vs nudged (standard error) | states |",
             "|---|---:|---:|---:|---:|---:|"]
    for shift_m, turn_deg in sorted({(x["shift_m"], x["turn_deg"]) for r in kept for x in r["nudged"]}):
        rows = [(r, next(x for x in r["nudged"] if (x["shift_m"], x["turn_deg"]) == (shift_m, turn_deg))) for r in kept]
        rhos = []
        for r, x in rows:
            both = [(a, b) for a, b in zip(r["start"], x["gains"]) if a is not None and b is not None]
            if len(both) >= 3:
                rho = _spearman(np.array([a for a, _ in both]), np.array([b for _, b in both]))
                if np.isfinite(rho):
                    rhos.append(rho)
        lines.append(f"| {1000 * shift_m:g} mm, {turn_deg:g} deg | {np.mean([x['height_diff_mm_mean'] for _, x in rows]):.2f} mm | "
                     f"{100 * np.mean([x['cells_over_2mm'] for _, x in rows]):.1f} % | {sum(x['same_window'] for _, x in rows)}/{len(rows)} | "
                     f"{np.mean(rhos):.3f} ({_standard_error(rhos):.3f}) | {len(rhos)} |")
    if model is not None:
        rho, se, states = fcn_ranking(kept, model)
        lines += ["", f"On the same states and pushes, `{model}`'s Q at the start observation ranks the gains from the start at "
                  f"Spearman {rho:.3f} (standard error {se:.3f}, {states} states)."]
    path.write_text("\n".join(lines) + "\n")
    return path
