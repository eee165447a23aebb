"""Does a restored state behave like the saved one? The same push repeated from one decision point inside
one process, with each restore method of ``aer.episode.branching``, and the wall cost of each restore.

For each pile (YCB, validation seeds from 300200: no committed study uses them; the first scene from
there that needs a push), one decision point is saved at the episode's start, ``pushes`` valid pushes are
drawn uniformly, and each is tried ``repeats`` times with each restore method, in the order given (so
the 'state_dict' repeats follow other pushes, as branches do). Writes ``out`` (markdown): per push and
method the visibility after each repeat, its range and the largest object position difference between
repeats; per method how many pushes repeated bit-identically and the restore's wall time; and whether
'fresh_physx' and 'rebuild' gave identical outcomes. Entry point: ``python -m studies.branching_check``.
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aer import seeds
from aer.config import check
from aer.episode.branching import Brancher, BranchingConfig, BranchOutcome, valid_actions
from aer.episode.config import EpisodeConfig
from aer.rundir import code_version

METHODS = ("state_dict", "fresh_physx", "rebuild")


@dataclass(frozen=True)
class BranchingCheckConfig:
    """Which piles, how many pushes and repeats, and where the report goes."""

    first_seed: int = 300_200
    """First pile seed (``aer.seeds.VALIDATION``; 300200 onwards is used by no committed study)."""
    piles: int = 3
    """Decision points (one per pile, at its start)."""
    pushes: int = 2
    """Valid pushes drawn per pile."""
    repeats: int = 3
    """Times each push is tried from the decision point with each restore method."""
    methods: tuple[str, ...] = METHODS
    """Restore methods to measure, in this order (see ``aer.episode.branching.BranchingConfig.restore``)."""
    num_objects: int = 12
    """Objects per pile (YCB)."""
    out: Path = Path("studies/branching_check/report.md")
    """The report."""

    def __post_init__(self):
        check(self.first_seed in seeds.VALIDATION, "first_seed", f"must be a validation seed ({seeds.VALIDATION})")
        check(self.piles >= 1 and self.pushes >= 1 and self.repeats >= 2, "repeats", "need piles >= 1, pushes >= 1, repeats >= 2")
        check(set(self.methods) <= set(METHODS) and self.methods, "methods", f"choose from {METHODS}")


def measure_pile(env, config: BranchingCheckConfig) -> dict:
    """One pile: reset, save its start, try every push ``repeats`` times with every method."""
    env.reset()
    seed = int(env.task.current_scene().seed)
    brancher = Brancher(env.task, env.config, perceiver=env.perceiver)
    point = brancher.save(planner_seed=seed)
    actions = valid_actions(point, config.pushes, np.random.default_rng(seed))
    runs = {}
    for method in config.methods:
        method_brancher = Brancher(env.task, env.config, BranchingConfig(restore=method), env.perceiver)
        for action in actions:
            runs[(method, action)] = [method_brancher.try_push(point, action) for _ in range(config.repeats)]
    return {"seed": seed, "visibility": point.visibility, "actions": actions, "runs": runs}


def spread(outcomes: list[BranchOutcome]) -> dict:
    """Visibility range (points), largest object position difference from the first repeat (mm), and
    whether every repeat is bit-identical to the first (statuses, visibilities, robot time, poses)."""
    first = outcomes[0].summary()
    poses = np.stack([o.object_poses[:, :3] for o in outcomes]).astype(np.float64)
    visibility = [o.visibility_after for o in outcomes]
    return {"visibility": visibility, "range_pts": 100 * (max(visibility) - min(visibility)),
            "max_position_mm": 1000 * float(np.abs(poses - poses[0]).max()),
            "identical": all(o.summary() == first for o in outcomes[1:]),
            "statuses": sorted({o.push.status for o in outcomes}), "sim_time_s": sorted({round(o.push.sim_time_s, 3) for o in outcomes}),
            "restore_ms": [1000 * o.restore_wall_s for o in outcomes]}


def run(config: BranchingCheckConfig, command: str) -> None:
    """Measure every pile and write the report to ``config.out``; ``command``: the command line, for the report."""
    from aer.episode.env import AEReorientEnv
    from aer_tasks.clutter import ClutterConfig

    episode = EpisodeConfig(task=ClutterConfig(num_objects=config.num_objects), skip_solved_scenes=True)
    start = time.perf_counter()
    env = AEReorientEnv(episode, seed=config.first_seed)
    try:
        piles = [measure_pile(env, config) for _ in range(config.piles)]
    finally:
        env.close()
    write_report(piles, config, command, time.perf_counter() - start)


def write_report(piles: list[dict], config: BranchingCheckConfig, command: str, wall_s: float) -> None:
    """The markdown report (see the module docstring)."""
    lines = [
        "# Branching: the same push repeated from one saved state, inside one process",
        "",
        f"Made by `{command}` at commit {code_version()} ({platform.node()}, 2 shared CPU cores, {wall_s / 60:.1f} min).",
        f"{len(piles)} YCB piles of {config.num_objects} objects (validation seeds from {config.first_seed}: the first that need a",
        f"push), one decision point at each pile's start, {config.pushes} uniformly drawn valid pushes, each tried {config.repeats}",
        "times per restore method (methods in the order below; the planner re-created with the pile's seed before",
        "each try). Restore methods (`aer/episode/branching.py`): `state_dict` = `task.set_state_dict` alone;",
        "`fresh_physx` = every entity moved into a new PhysX scene, then `set_state_dict`; `rebuild` = the scene",
        "rebuilt from the pile's scene file (`reset(options={'scene': ...})`), then `set_state_dict`.",
        "",
        "## Per method",
        "",
        "| method | pushes repeated bit-identically | mean / max visibility range, pts | max object position difference, mm | restore wall, ms (median) |",
        "|---|---|---|---|---|",
    ]
    for method in config.methods:
        stats = [spread(r) for pile in piles for (m, _), r in pile["runs"].items() if m == method]
        restore = np.median([t for s in stats for t in s["restore_ms"]])
        lines.append(f"| {method} | {sum(s['identical'] for s in stats)} of {len(stats)} | {np.mean([s['range_pts'] for s in stats]):.1f} / "
                     f"{max(s['range_pts'] for s in stats):.1f} | {max(s['max_position_mm'] for s in stats):.2f} | {restore:.0f} |")
    lines += _cross_method(piles, config) + ["", "## Per push", "",
              "| pile seed (start visibility) | action | method | visibility after each repeat | range, pts | max position diff, mm | statuses | robot time, s |",
              "|---|---|---|---|---|---|---|---|"]
    for pile in piles:
        for (method, action), outcomes in pile["runs"].items():
            s = spread(outcomes)
            lines.append(f"| {pile['seed']} ({pile['visibility']:.3f}) | {action} | {method} | {', '.join(f'{v:.4f}' for v in s['visibility'])} | "
                         f"{s['range_pts']:.1f} | {s['max_position_mm']:.2f} | {', '.join(s['statuses'])} | {', '.join(map(str, s['sim_time_s']))} |")
    config.out.parent.mkdir(parents=True, exist_ok=True)
    config.out.write_text("\n".join(lines) + "\n")


def _cross_method(piles: list[dict], config: BranchingCheckConfig) -> list[str]:
    """Whether 'fresh_physx' and 'rebuild' gave the same outcome for every push (first repeats compared)."""
    if not {"fresh_physx", "rebuild"} <= set(config.methods):
        return []
    same = [pile["runs"][("fresh_physx", a)][0].summary() == pile["runs"][("rebuild", a)][0].summary() for pile in piles for a in pile["actions"]]
    return ["", f"`fresh_physx` and `rebuild` gave bit-identical outcomes for {sum(same)} of {len(same)} pushes."]
