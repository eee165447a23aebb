"""The branching collector: many pushes tried from each saved state, every object's outcome recorded.

Per pile (a seed of ``aer.seeds.PUSH_DATA``, or of the validation push data): reset the episode; then at up to ``decisions_per_pile``
decision points, save the state, try ``pushes_per_decision`` valid pushes drawn uniformly, each from an
exact restore, and continue the episode from the last of them (with ``model``, that last push is instead the
one the model picks there, so that the later decision points are the states that policy reaches: DAgger's
on-policy states, collected by ``aer.learning.on_policy``), after a real grasp of the target tried as
the env does (a pile ends when that grasp holds, the target leaves sight, nothing is valid to push or the
physics faults). Each pile is one job in a fresh process (``aer.jobs``: on this machine, or a Ray
cluster's), so a pile's record is the same whichever worker or node collects it, whatever ran before it
(PhysX state carried over between episodes of one process in an earlier measurement, ``STACK-NOTES``); the
driver alone writes
each record (``aer.pushdata.store``), atomically, so a killed run resumes where it stopped: piles with a
record are skipped. ``manifest.json`` (command, commits, seeds, counts, wall time) is rewritten from the
records after each run.

Entry point: ``scripts/collect_pushes.py`` (``--config configs/collect.yaml``).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aer import seeds
from aer.config import check, to_dict
from aer.episode.branching import Brancher, BranchingConfig, BranchOutcome, DecisionPoint, valid_actions
from aer.episode.config import EpisodeConfig
from aer.jobs import BackendConfig
from aer.pushdata.store import PileRecord, flatten_state, load_pile, pile_bytes, pile_checksums, pile_path, write_pile_bytes
from aer.rundir import code_version, sole_writer
from aer_tasks.clutter import ClutterConfig


def _training_episode() -> EpisodeConfig:
    return EpisodeConfig(task=ClutterConfig(num_objects=12, asset_set="ycb", target_visibility_range=(0.01, 0.9)))


@dataclass(frozen=True)
class CollectConfig:
    """One collection run (``configs/collect.yaml`` holds these defaults)."""

    name: str = "collect"
    out_dir: str = "data/push_data"
    """The dataset folder: ``piles/<seed>.npz`` and ``manifest.json``."""
    first_seed: int = seeds.PUSH_DATA.first
    """First pile seed: a registered training range (``aer.seeds.PUSH_DATA``), or a validation range for data
    that only chooses models (``aer.seeds.PUSH_VALIDATION_FIRST``, ``configs/collect_val.yaml``)."""
    piles: int = 750
    """Piles to collect (seeds ``first_seed`` ... ``first_seed + piles - 1``); most end after one or two
    decision points (the continuation's grasp holds), so 750 piles give about 1,000 decision points."""
    decisions_per_pile: int = 3
    """Decision points per pile at most (the start, then after each continuation push)."""
    pushes_per_decision: int = 10
    """Valid pushes tried from each decision point (the last one is the one the episode continues from)."""
    workers: int = 2
    """Worker processes (each ~1 GiB) with the local backend."""
    backend: BackendConfig = field(default_factory=BackendConfig)
    """Where the piles run: this machine ('local') or a Ray cluster ('ray'; ``aer.jobs``)."""
    pile_timeout_s: float = 1800.0
    """A pile's process still running after this long is stopped and the pile left for the next run, seconds."""
    episode: EpisodeConfig = field(default_factory=_training_episode)
    """Scenes, perception, skills: training's (12 YCB objects, target visibility in (0.01, 0.9))."""
    branching: BranchingConfig = field(default_factory=BranchingConfig)
    model: Path | None = None
    """A push FCN (``model.pt``) whose own pick each decision point's last push is, tried after the first
    ``pushes_per_decision - 1`` random ones (``aer.learning.on_policy`` collects such piles); None: the last
    of the random pushes."""

    def __post_init__(self):
        check(self.piles >= 1 and self.decisions_per_pile >= 1, "piles", "piles and decisions_per_pile must be >= 1")
        check(self.pushes_per_decision >= 1, "pushes_per_decision", "must be >= 1")
        check(self.workers >= 1, "workers", "must be >= 1")
        check(self.pile_timeout_s > 0, "pile_timeout_s", f"must be > 0, got {self.pile_timeout_s}")
        last = self.first_seed + self.piles - 1
        check(seeds.range_of(self.first_seed) is seeds.range_of(last) and seeds.range_of(last).role in ("training", "validation"),
              "first_seed", f"piles {self.first_seed}-{last} must lie in one registered training range (aer.seeds.PUSH_DATA) "
              "or, for data that only chooses models, one validation range (aer.seeds.PUSH_VALIDATION_FIRST)")

    @property
    def pile_seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.piles)


def collect_pile(env, config: CollectConfig, seed: int, pick: Callable[[DecisionPoint], int] | None = None) -> PileRecord:
    """Collect pile ``seed`` with ``env`` (an ``AEReorientEnv`` built with ``config.episode``). ``pick``: the push
    each decision point continues from, as a valid action of the point (tried last, after the first
    ``pushes_per_decision - 1`` random ones that differ from it); None: the last random push."""
    start, started = time.perf_counter(), time.time()
    env.set_seed(seed)
    first = env.reset()
    task = env.task
    meta = {"seed": seed, "scene": task.current_scene().to_json(), "commit": code_version(), "skipped": ""}
    points, pushes = [], []
    if bool(first["done"]):
        meta["skipped"] = env.state.end_reason
    else:
        brancher = Brancher(task, config.episode, BranchingConfig(**{**to_dict(config.branching), "restore_after": False}), env.perceiver)
        rng = np.random.default_rng(seed)
        for d in range(config.decisions_per_pile):
            point = brancher.save(seeds.decision_seed(seed, d))
            if not point.perception.any_valid_push:
                break
            actions = valid_actions(point, config.pushes_per_decision, rng)
            if pick is not None:
                chosen = pick(point)
                actions = [a for a in actions if a != chosen][: config.pushes_per_decision - 1] + [chosen]
            outcomes = [brancher.try_push(point, a, then_grasp=(i == len(actions) - 1)) for i, a in enumerate(actions)]
            points.append(point)
            pushes += [(len(points) - 1, o) for o in outcomes]
            last = outcomes[-1]
            if (last.grasp is not None and last.grasp.ok) or not last.target_seen or last.physics_fault or task.agent.attached() is not None:
                break
    if not points and not meta["skipped"]:  # the first look already had no valid push
        meta["skipped"] = "no_valid_push"
    meta.update(wall_s=time.perf_counter() - start, started=started, finished=time.time())
    return _record(points, pushes, meta)


def _record(points: list[DecisionPoint], pushes: list[tuple[int, BranchOutcome]], meta: dict) -> PileRecord:
    """The arrays of ``aer.pushdata.store`` from decision points and their outcomes."""
    n = len(meta["scene"]["objects"])
    layout = flatten_state(points[0].sim_state)[1] if points else []
    width = sum(k for _, k in layout)  # floats in one flattened state
    meta = {**meta, "state_layout": layout}
    flat = lambda state: flatten_state(state)[0]  # noqa: E731
    windows = [[(-1, -1) if w is None else (w.row0, w.col0) for w in p.windows] for p in points]
    outcomes = [o for _, o in pushes]
    arrays = {
        "decision_state": np.array([flat(p.sim_state) for p in points], np.float32).reshape(len(points), width),
        "decision_poses": np.array([p.objects.poses for p in points], np.float32).reshape(len(points), n, 7),
        "decision_visible": np.array([p.objects.visible for p in points], np.int32).reshape(len(points), n),
        "decision_alone": np.array([p.objects.alone for p in points], np.int32).reshape(len(points), n),
        "decision_windows": np.array(windows, np.int16).reshape(len(points), n, 2),
        "decision_seed": np.array([p.planner_seed for p in points], np.int64),
        "push_decision": np.array([d for d, _ in pushes], np.int32),
        "push_action": np.array([o.action for o in outcomes], np.int64),
        "push_direction": np.array([o.push.direction for o in outcomes], np.int8),
        "push_start_xy": np.array([o.push.start_xy for o in outcomes], np.float64).reshape(len(outcomes), 2),
        "push_status": np.array([o.push.status for o in outcomes], str),
        "push_sim_time_s": np.array([o.push.sim_time_s for o in outcomes], np.float32),
        "push_wall_s": np.array([o.restore_wall_s + o.push_wall_s for o in outcomes], np.float32),
        "push_timing_s": np.array([(o.restore_wall_s, o.push.planning_time_s, o.push_wall_s - o.look_wall_s, o.look_wall_s) for o in outcomes],
                                  np.float32).reshape(len(outcomes), 4),
        "push_visible": np.array([o.after.visible for o in outcomes], np.int32).reshape(len(outcomes), n),
        "push_alone": np.array([o.after.alone for o in outcomes], np.int32).reshape(len(outcomes), n),
        "push_changed_cells": np.array([o.changed_cells for o in outcomes], np.int32).reshape(len(outcomes), n),
        "push_state": np.array([flat(o.sim_state_after) for o in outcomes], np.float32).reshape(len(outcomes), width),
        "push_grasp": np.array(["" if o.grasp is None else o.grasp.status for o in outcomes], str),
        "push_fault": np.array([o.physics_fault for o in outcomes], str),
    }
    return PileRecord(arrays, meta)


def collect(config: CollectConfig, command: str = "", progress: bool = True, module: str = __name__) -> Path:
    """Collect every pile of ``config`` without a record yet, one job of ``module`` each (a module whose
    ``python -m`` collects one pile: this one, or ``aer.learning.on_policy`` for piles that continue from a
    model's pick); then rewrite the manifest. Returns the dataset folder. Refused (:class:`ConfigError`) while
    another run collects into the same folder (:func:`aer.rundir.sole_writer`)."""
    check(config.model is None or module != __name__, "model",
          "piles that continue from a model's pick are collected by aer.learning.on_policy.collect_on_policy (scripts/collect_pushes.py does so)")
    folder = Path(config.out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    with sole_writer(folder / "piles"):
        _collect_pending(config, folder, command, progress, module)
    return folder


def _collect_pending(config: CollectConfig, folder: Path, command: str, progress: bool, module: str) -> None:
    """Collect the piles of ``config`` without a record in ``folder`` yet, one job each (``aer.jobs``), the
    driver writing each record as it comes; then rewrite the manifest. A pile whose job failed is logged to
    ``errors.log`` and left without a record, as one lost with its Ray node: the next run tries it again."""
    import base64

    from aer.jobs import run_jobs, worker_environment

    pending = [s for s in config.pile_seeds if not pile_path(folder, s).is_file()]
    start = time.perf_counter()
    jobs = [{"config": to_dict(config), "seed": seed} for seed in pending]
    failed = 0
    with (folder / "errors.log").open("a") as log:
        for done in run_jobs(module, jobs, workers=config.workers, backend=config.backend, timeout_s=config.pile_timeout_s,
                             asset_set=config.episode.task.asset_set, env=worker_environment(min(config.workers, len(pending) or 1)),
                             progress="piles" if progress else ""):
            if done.result is not None:
                write_pile_bytes(base64.b64decode(done.result["pile"]), pile_path(folder, done.job["seed"]))
                continue
            failed += 1
            log.write(f"pile {done.job['seed']} ({done.node}): {done.error}\n{done.stderr}\n")
            log.flush()
    write_manifest(config, command, time.perf_counter() - start)
    if failed:
        raise RuntimeError(f"{failed} pile(s) failed or were lost: see {folder / 'errors.log'}; run the same command again to retry them")


def write_manifest(config: CollectConfig, command: str, run_wall_s: float) -> dict:
    """Rewrite ``manifest.json`` from the dataset's pile records (their counts and commits), adding this
    run's command and wall time to the runs listed."""
    from aer.pushdata.labels import pile_examples

    folder = Path(config.out_dir)
    path = folder / "manifest.json"
    old = json.loads(path.read_text()) if path.is_file() else {"runs": []}
    records = [load_pile(p) for p in sorted((folder / "piles").glob("*.npz"))]
    examples = sum(len(pile_examples(r, config.episode.change_cells, "none", None)["action"]) for r in records)
    manifest = {
        "dataset": "branching push data (aer.pushdata): states and outcomes, no images",
        "config": to_dict(config),
        "seeds": {"range": str(seeds.range_of(config.first_seed)), "first": config.first_seed, "piles": config.piles,
                  "collected": sorted(int(r.meta["seed"]) for r in records)},
        "commits": sorted({r.meta["commit"] for r in records}),
        "piles": len(records), "piles_skipped": sum(bool(r.meta["skipped"]) for r in records),
        "decision_points": sum(r.num_decisions for r in records), "pushes": sum(r.num_pushes for r in records),
        "executed_pushes": int(sum(r.executed.sum() for r in records)),
        "grasp_attempts": int(sum((r.arrays["push_grasp"] != "").sum() for r in records)),
        "labelled_examples": examples,
        "pile_wall_s": sum(r.meta["wall_s"] for r in records),
        "runs": old["runs"] + [{"command": command, "commit": code_version(), "wall_s": run_wall_s, "workers": config.workers}],
        "checksums": pile_checksums(folder),
    }
    path.write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def pile_job(job: dict, pick_for: Callable[[CollectConfig], Callable[[DecisionPoint], int] | None] = lambda config: None) -> None:
    """One pile in this fresh process (``python -m aer.pushdata.collect '{"config": ..., "seed": ...}'``): its
    record's file bytes, base64, as the job's result. ``pick_for``: the config's continuation (see :func:`collect_pile`)."""
    import base64

    from aer.config import from_dict
    from aer.episode.env import AEReorientEnv
    from aer.jobs import print_result

    config = from_dict(CollectConfig, job["config"], source="collection job")
    env = AEReorientEnv(config.episode, seed=job["seed"])
    try:
        record = collect_pile(env, config, job["seed"], pick_for(config))
    finally:
        env.close()
    print_result({"pile": base64.b64encode(pile_bytes(record)).decode()})


if __name__ == "__main__":
    pile_job(json.loads(sys.argv[1]))
