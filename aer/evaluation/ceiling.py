"""The ceiling a push choice can reach: many valid pushes tried from each occluded start state.

For each held-out pile (``aer.seeds.CEILING``, target below 50 % visible at the start), the start is
saved and ``pushes`` valid pushes drawn uniformly are each tried from an exact restore
(``aer.episode.branching``). Then, for repeatability, one drawn push is tried again from a second restore,
moved by one ROI cell (2 mm) and turned by one direction step (22.5 deg), and the state's best push is
moved by one cell. Each state is one job in a fresh process (``aer.jobs``: ``workers`` at a time on this
machine, or on a Ray cluster), so its record is the same whichever worker or node measures it, whatever ran
before it; the driver
alone appends the records (JSON lines, one file per first seed, one line per seed in the order they end), so
a killed run resumes with the seeds that have none, and two drivers can split the seeds (different
``first_seed``). A record holds every push's target gain and reward; :func:`write_report` turns them into
``results/ceiling/ceiling.md`` with a figure. Entry point: ``scripts/ceiling.py``.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aer import seeds
from aer.config import check, to_dict
from aer.episode.branching import Brancher, BranchOutcome, DecisionPoint, valid_actions
from aer.episode.config import EpisodeConfig
from aer.episode.reward import push_reward
from aer.geometry import NUM_DIRECTIONS, ROI, decode_action, encode_action
from aer.jobs import BackendConfig
from aer_tasks.clutter import ClutterConfig


def _occluded_episode() -> EpisodeConfig:
    return EpisodeConfig(task=ClutterConfig(num_objects=12, asset_set="ycb", target_visibility_range=(0.01, 0.5)))


@dataclass(frozen=True)
class CeilingConfig:
    """Which piles, how many pushes per state, and where the records and the report go."""

    first_seed: int = seeds.CEILING.first
    """First pile seed (``aer.seeds.CEILING``: held out from training and choosing)."""
    states: int = 100
    """Start states to measure (piles that cannot be explored are skipped and not counted)."""
    pushes: int = 16
    """Valid pushes drawn per state."""
    episode: EpisodeConfig = field(default_factory=_occluded_episode)
    """The occluded kind: 12 YCB objects, the target below 50 % visible."""
    out_dir: Path = Path("results/ceiling/states")
    """The per-state records (``states-<first_seed>.jsonl``); the report goes beside the folder (``ceiling.md``)."""
    report_only: bool = False
    """Only rewrite the report from every records file in ``out_dir`` (e.g. after two processes split the seeds)."""
    workers: int = 1
    """Worker processes (each ~1 GiB) with the local backend."""
    backend: BackendConfig = field(default_factory=BackendConfig)
    """Where the states run: this machine ('local') or a Ray cluster ('ray'; ``aer.jobs``)."""
    state_timeout_s: float = 1800.0
    """A state's process still running after this long is stopped and the state left for the next run, seconds."""

    def __post_init__(self):
        check(seeds.range_of(self.first_seed) is seeds.CEILING, "first_seed", f"must be a ceiling seed ({seeds.CEILING})")
        check(self.states >= 1 and self.pushes >= 2, "pushes", "need states >= 1 and pushes >= 2")
        check(self.workers >= 1, "workers", f"must be >= 1, got {self.workers}")
        check(self.state_timeout_s > 0, "state_timeout_s", f"must be > 0, got {self.state_timeout_s}")

    @property
    def records(self) -> Path:
        return self.out_dir / f"states-{self.first_seed}.jsonl"


def measure(config: CeilingConfig, progress: bool = True) -> Path:
    """Measure states until ``config.states`` are recorded (resuming ``config.records``), one job per seed, the
    lowest seeds without a record first; returns the records' path. A state whose job failed is logged to
    ``errors.log`` beside the records and left for the next run (a :class:`RuntimeError` says so at the end).
    Refused (:class:`ConfigError`) while another run writes the same records (:func:`aer.rundir.sole_writer`)."""
    from aer.jobs import run_jobs, worker_environment
    from aer.rundir import sole_writer

    config.out_dir.mkdir(parents=True, exist_ok=True)
    failed = 0
    with sole_writer(config.records), (config.out_dir / "errors.log").open("a") as log:
        recorded = _recorded(config)  # before appending: a torn last line goes first
        with config.records.open("a") as out:
            while (missing := config.states - sum(not r["skipped"] for r in recorded.values())) > 0 and not failed:
                seeds_to_run = [s for s in range(config.first_seed, seeds.CEILING.stop) if s not in recorded][:missing]
                check(len(seeds_to_run) == missing, "first_seed", f"the ceiling range ({seeds.CEILING}) has no seeds left after {config.first_seed}")
                jobs = [{"config": to_dict(config), "seed": s} for s in seeds_to_run]
                for done in run_jobs("aer.evaluation.ceiling", jobs, workers=config.workers, backend=config.backend, timeout_s=config.state_timeout_s,
                                     asset_set=config.episode.task.asset_set, env=worker_environment(min(config.workers, len(jobs))),
                                     progress="ceiling states" if progress else ""):
                    if done.result is not None:
                        out.write(json.dumps(done.result) + "\n")
                        out.flush()
                        recorded[done.job["seed"]] = done.result
                        continue
                    failed += 1
                    log.write(f"state {done.job['seed']} ({done.node}): {done.error}\n{done.stderr}\n")
                    log.flush()
    if failed:
        raise RuntimeError(f"{failed} state(s) failed or were lost: see {config.out_dir / 'errors.log'}; run the same command again to retry them")
    return config.records


def _recorded(config: CeilingConfig) -> dict[int, dict]:
    """The records of ``config.records`` by seed (a torn last line, from a killed driver, is dropped from the file)."""
    if not config.records.is_file():
        return {}
    lines = config.records.read_text().splitlines()
    whole = [line for line in lines if line.strip().endswith("}")]
    if len(whole) != len(lines):
        config.records.write_text("".join(line + "\n" for line in whole))
    return {r["seed"]: r for r in map(json.loads, whole)}


def measure_state(env, config: CeilingConfig, seed: int) -> dict:
    """One pile's start state: the drawn pushes, the repeats and the twins (see the module docstring)."""
    start = time.perf_counter()
    env.set_seed(seed)
    first = env.reset()
    if bool(first["done"]):
        return {"seed": seed, "skipped": env.state.end_reason}
    brancher = Brancher(env.task, config.episode, perceiver=env.perceiver)
    point = brancher.save(env.decision_seed())
    rng = np.random.default_rng(seed)
    drawn = valid_actions(point, config.pushes, rng)
    outcomes = [brancher.try_push(point, a) for a in drawn]
    swept = [i for i, o in enumerate(outcomes) if o.push.swept]
    probe = int(rng.choice(swept)) if swept else 0
    best = max(swept, key=lambda i: outcomes[i].gain) if swept else 0
    twins = {
        "repeat": drawn[probe],
        "cell": _twin(point, drawn[probe], rng, cell=True),
        "direction": _twin(point, drawn[probe], rng, cell=False),
        "best_cell": _twin(point, drawn[best], rng, cell=True),
    }
    twin_outcomes = {k: (None if a is None else brancher.try_push(point, a)) for k, a in twins.items()}
    return {
        "seed": seed, "skipped": "", "start_visibility": point.visibility, "valid_pushes": int(point.perception.action_mask.sum()),
        "pushes": [_summary(o, config) for o in outcomes], "probe": probe, "best": best,
        "twins": {k: (None if o is None else {"of": probe if k != "best_cell" else best, **_summary(o, config)}) for k, o in twin_outcomes.items()},
        "repeat_identical": twin_outcomes["repeat"].summary() == outcomes[probe].summary(),
        "wall_s": time.perf_counter() - start,
    }


def _twin(point: DecisionPoint, action: int, rng: np.random.Generator, cell: bool) -> int | None:
    """``action`` moved by one ROI cell (a random one of the 4 neighbours) or turned by one direction step
    (either way), if that push is valid too; else the other choices in turn; None if none is."""
    direction, row, col = (int(v) for v in decode_action(action))
    if cell:
        moves = [(direction, row + dr, col + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))]
    else:
        moves = [((direction + step) % NUM_DIRECTIONS, row, col) for step in (1, -1)]
    mask = point.perception.action_mask
    for i in rng.permutation(len(moves)):
        d, r, c = moves[i]
        if 0 <= r < ROI and 0 <= c < ROI and mask[d, r, c]:
            return int(encode_action(d, r, c))
    return None


def _summary(outcome: BranchOutcome, config: CeilingConfig) -> dict:
    changed = bool(outcome.changed_cells[outcome.target_index] >= config.episode.change_cells)
    return {
        "action": outcome.action, "status": outcome.push.status, "gain": outcome.gain if outcome.push.swept else 0.0,
        "reward": push_reward(outcome.gain, changed) if outcome.push.swept else 0.0, "changed": changed,
        "visibility_after": outcome.visibility_after, "moved": len(outcome.push.moved), "wall_s": outcome.restore_wall_s + outcome.push_wall_s,
        "object_gains": (outcome.after.visibility - outcome.before.visibility).round(5).tolist(),
    }


def _job(job: dict) -> None:
    """One state in this fresh process (``python -m aer.evaluation.ceiling '{"config": ..., "seed": ...}'``): its record as the job's result."""
    from aer.config import from_dict
    from aer.episode.env import AEReorientEnv
    from aer.jobs import print_result

    config = from_dict(CeilingConfig, job["config"], source="ceiling job")
    env = AEReorientEnv(config.episode, seed=job["seed"])
    try:
        record = measure_state(env, config, job["seed"])
    finally:
        env.close()
    print_result(record)


if __name__ == "__main__":
    _job(json.loads(sys.argv[1]))
