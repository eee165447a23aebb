"""Can a branch skip the arm's moves through free space? Labels of teleported branches against the env's push.

For each pile (12 YCB objects, validation seeds from ``manifest.json``'s ``first_seed``: the first scenes
that need a push), one decision point is saved at the episode's start and ``pushes`` valid pushes are drawn
uniformly. Each push is tried three times from an exact restore:

- ``simulated``: the env's push (the collector's default), planner seeded with the decision point's seed;
- ``teleported``: the same, with the approach and the way back not simulated
  (``BranchingConfig.free_motion='teleported'``, ``aer.skills.push``);
- ``reseeded``: the env's push with another planner seed: how much the env's own push changes when only
  the planner's random draws (IK restarts, RRT samples) do, the yardstick for the teleported differences.

The report (``out``, markdown, and ``out`` with ``.json``: every push's statuses, gains and wall times)
gives, for ``teleported`` and ``reseeded`` against ``simulated``: how often the push's status agrees, the
target's visibility gain difference (median, 90th percentile, share beyond 5 points, share identical,
Spearman over pushes), the same for every object seen at the decision point, and the wall time a branch
takes. Entry point: ``python -m studies.teleport``.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from aer import seeds
from aer.config import check
from aer.episode.branching import Brancher, BranchingConfig, valid_actions
from aer.pushdata.collect import CollectConfig
from aer.rundir import code_version
from studies import manifest

VARIANTS = ("simulated", "teleported", "reseeded")
RESEED_OFFSET = 7919
"""The ``reseeded`` branch's planner seed is the decision point's plus this."""
FAR_PTS = 5.0
"""A gain difference beyond this many visibility points counts as a different label."""


@dataclass(frozen=True)
class TeleportCheckConfig:
    """Which piles, how many pushes, and where the report goes."""

    first_seed: int = manifest("teleport")["first_seed"]
    piles: int = 12
    """Piles tried from ``first_seed`` on (one decision point each; piles that need no push are skipped)."""
    pushes: int = 8
    """Valid pushes drawn per decision point."""
    out: Path = Path("studies/teleport/report.md")

    def __post_init__(self):
        check(self.first_seed in seeds.VALIDATION and self.first_seed + self.piles - 1 in seeds.VALIDATION, "first_seed",
              f"piles must be validation seeds ({seeds.VALIDATION})")
        check(self.piles >= 1 and self.pushes >= 2, "pushes", "need piles >= 1 and pushes >= 2")


def measure_pile(env, seed: int, pushes: int) -> list[dict]:
    """Every push of pile ``seed`` tried as each of ``VARIANTS``: one dict per push (empty when the pile
    needs no push)."""
    env.set_seed(seed)
    if bool(env.reset()["done"]):
        return []
    episode = env.config
    branchers = {
        "simulated": Brancher(env.task, episode, BranchingConfig(restore_after=False), env.perceiver),
        "teleported": Brancher(env.task, episode, BranchingConfig(restore_after=False, free_motion="teleported"), env.perceiver),
    }
    branchers["reseeded"] = branchers["simulated"]
    point = branchers["simulated"].save(seeds.decision_seed(seed, 0))
    points = {"simulated": point, "teleported": point, "reseeded": dataclasses.replace(point, planner_seed=point.planner_seed + RESEED_OFFSET)}
    rows = []
    for action in valid_actions(point, pushes, np.random.default_rng(seed)):
        row = {"seed": seed, "action": int(action), "seen_before": (point.objects.visible > 0).tolist()}
        for name in VARIANTS:
            start = time.perf_counter()
            outcome = branchers[name].try_push(points[name], action)
            row[name] = {"status": outcome.push.status, "swept": outcome.push.swept, "gain": outcome.gain, "wall_s": time.perf_counter() - start,
                         "object_gains": (outcome.after.visibility - point.objects.visibility).tolist()}
        rows.append(row)
    return rows


def agreement(rows: list[dict], variant: str) -> dict:
    """``variant`` against ``simulated`` over ``rows``: status agreement, and the target's and every seen
    object's gain differences (points) over the pushes both executed with the same status."""
    same = [r for r in rows if r[variant]["status"] == r["simulated"]["status"]]
    executed = [r for r in same if r["simulated"]["swept"]]
    ref, other = (np.array([r[v]["gain"] for r in executed]) for v in ("simulated", variant))
    diff = 100 * np.abs(ref - other)
    objects = np.concatenate([100 * np.abs(np.subtract(r["simulated"]["object_gains"], r[variant]["object_gains"]))[r["seen_before"]]
                              for r in executed])
    return {"pushes": len(rows), "status_agrees": len(same), "executed": len(executed), "median_pts": float(np.median(diff)),
            "p90_pts": float(np.percentile(diff, 90)), "far": int(np.sum(diff > FAR_PTS)), "identical": int(np.sum(diff == 0)),
            "spearman": float(spearmanr(ref, other)[0]), "objects": len(objects), "objects_far": int(np.sum(objects > FAR_PTS)),
            "objects_median_pts": float(np.median(objects)),
            "wall_s": float(np.mean([r[variant]["wall_s"] for r in rows if r[variant]["swept"]]))}


def run(config: TeleportCheckConfig, command: str) -> dict:
    """Measure the piles and write the report; returns the agreement of each variant."""
    from aer.episode.env import AEReorientEnv

    episode = CollectConfig().episode
    start = time.perf_counter()
    env = AEReorientEnv(episode, seed=config.first_seed)
    try:
        rows = [row for seed in range(config.first_seed, config.first_seed + config.piles) for row in measure_pile(env, seed, config.pushes)]
    finally:
        env.close()
    stats = {v: agreement(rows, v) for v in VARIANTS}
    config.out.parent.mkdir(parents=True, exist_ok=True)
    config.out.with_suffix(".json").write_text(json.dumps({"command": command, "commit": code_version(), "agreement": stats, "pushes": rows}) + "\n")
    config.out.write_text(_report(stats, rows, config, command, time.perf_counter() - start))
    return stats


def _report(stats: dict, rows: list[dict], config: TeleportCheckConfig, command: str, wall_s: float) -> str:
    piles = len({r["seed"] for r in rows})
    lines = [
        "# Teleported free motion: labels of branches that skip the arm's moves through free space",
        "",
        f"Made by `{command}` at commit {code_version()} ({platform.node()}, {wall_s / 60:.1f} min): {len(rows)} valid pushes drawn uniformly",
        f"at the start of {piles} piles (12 YCB objects, validation seeds {config.first_seed}-{config.first_seed + config.piles - 1}), each tried",
        "from an exact restore as the env's push (`simulated`), with the approach and the way back teleported (`teleported`),",
        f"and as the env's push with another planner seed (`reseeded`, the decision seed + {RESEED_OFFSET}). Module: `studies/teleport/study.py`.",
        "",
        f"| against `simulated` | status agrees | executed, same status | target gain diff, median / p90, pts | beyond {FAR_PTS:.0f} pts | identical |"
        " Spearman | seen objects beyond 5 pts | branch wall, s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in ("teleported", "reseeded"):
        s = stats[name]
        lines.append(f"| {name} | {s['status_agrees']} of {s['pushes']} | {s['executed']} | {s['median_pts']:.2f} / {s['p90_pts']:.1f} | "
                     f"{s['far']} ({100 * s['far'] / s['executed']:.0f} %) | {s['identical']} | {s['spearman']:.3f} | "
                     f"{s['objects_far']} of {s['objects']} | {s['wall_s']:.2f} |")
    t, r, sim = stats["teleported"], stats["reseeded"], stats["simulated"]
    far_t, far_r = 100 * t["far"] / t["executed"], 100 * r["far"] / r["executed"]
    verdict = ("so a teleported branch is not the push the env would execute, and the collector keeps `free_motion: simulated`."
               if far_t > far_r + FAR_PTS else "as close to the env's push as another planner seed: teleporting is a fair trade here.")
    lines += [
        "",
        f"A simulated branch takes {sim['wall_s']:.2f} s, a teleported one {t['wall_s']:.2f} s ({100 * (1 - t['wall_s'] / sim['wall_s']):.0f} % less). "
        f"{far_t:.0f} % of the teleported pushes label the target more than {FAR_PTS:.0f} points away from the env's push (Spearman "
        f"{t['spearman']:.3f}), against {far_r:.0f} % with another planner seed ({r['identical']} of {r['executed']} identical); {verdict}",
    ]
    return "\n".join(lines) + "\n"
