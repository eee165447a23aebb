"""Evaluation: run a method on a scene set, one episode per fresh worker process, one JSONL line each.

Reproducibility: the CPU sim is bit-reproducible for the same call sequence in a fresh process, but
PhysX state carries over between episodes inside one process; so every episode runs in its own process
(a pool with ``maxtasksperchild=1``). Resumability: each finished episode is appended (and flushed) to
``<out_dir>/<method>__<scenes>.jsonl``; a rerun skips the episodes already there, so an interrupted
evaluation loses at most the episodes in flight and never repeats one.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from aer.config import check

METHODS = ("none", "random", "heuristic")
"""Methods runnable now; 'learned' arrives with the trained FCN."""


@dataclass(frozen=True)
class EvalConfig:
    """What to evaluate, on which scenes, and where the records go."""

    method: Literal["none", "random", "heuristic"] = "none"
    """'none' (ReorientBot-style: grasp, reorient, place), 'random' or 'heuristic' pushes when the grasp fails."""
    scenes: str = "random"
    """'random' (``episodes`` seeds from ``first_seed``), 'challenging' (the 6 shipped scene files), or a
    folder of scene files."""
    episodes: int = 100
    """Episodes with ``scenes: random`` (scene files: one episode per file)."""
    first_seed: int = 0
    """First seed of the random scenes (training and validation use other seeds)."""
    workers: int = 1
    """Worker processes (one fresh process per episode)."""
    num_objects: int = 12
    """Objects per random pile."""
    asset_set: str = "ycb"
    """'ycb' or 'proxy'."""
    max_pushes: int = 10
    """Push budget per episode."""
    intermediate_release: bool = True
    """Allow the place's intermediate release (needs the class's settle table, built once and cached)."""
    out_dir: Path = Path("results/eval")
    """Folder of the JSONL files."""

    def __post_init__(self):
        check(self.method in METHODS, "method", f"must be one of {', '.join(METHODS)}, got {self.method!r}")
        check(self.episodes >= 1 and self.workers >= 1, "episodes", "episodes and workers must be at least 1")
        check(self.asset_set in ("ycb", "proxy"), "asset_set", f"must be 'ycb' or 'proxy', got {self.asset_set!r}")
        check(self.max_pushes >= 1, "max_pushes", "must be at least 1")
        if self.scenes not in ("random", "challenging"):
            check(Path(self.scenes).is_dir(), "scenes", f"must be 'random', 'challenging' or a folder, got {self.scenes!r}")

    @property
    def jsonl_path(self) -> Path:
        name = self.scenes if self.scenes in ("random", "challenging") else Path(self.scenes).name
        return self.out_dir / f"{self.method}__{name}.jsonl"


def episode_specs(config: EvalConfig) -> list[dict]:
    """One dict per episode: ``{"episode": i, "seed": s}`` or ``{"episode": i, "scene_file": path}``."""
    if config.scenes == "random":
        return [{"episode": i, "seed": config.first_seed + i} for i in range(config.episodes)]
    if config.scenes == "challenging":
        from aer_tasks.scene_sets import challenging_scene_paths

        files = challenging_scene_paths()
    else:
        files = sorted(Path(config.scenes).glob("*.json"))
    return [{"episode": i, "scene_file": str(f)} for i, f in enumerate(files)]


def finished_episodes(path: Path) -> set[int]:
    """Episode indices already recorded in ``path`` (a torn last line from a kill is ignored)."""
    done = set()
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                done.add(int(json.loads(line)["episode"]))
            except (ValueError, KeyError):
                continue
    return done


def evaluate(config: EvalConfig, progress: bool = True) -> Path:
    """Run the pending episodes of ``config`` and append their records; returns the JSONL path."""
    from tqdm import tqdm

    path = config.jsonl_path
    path.parent.mkdir(parents=True, exist_ok=True)
    _drop_torn_line(path)
    done = finished_episodes(path)
    pending = [spec for spec in episode_specs(config) if spec["episode"] not in done]
    context = mp.get_context("spawn")
    with context.Pool(config.workers, maxtasksperchild=1) as pool, path.open("a") as out:
        records = pool.imap_unordered(_run_episode_job, [(config, spec) for spec in pending])
        for record in tqdm(records, total=len(pending), desc=f"{config.method} on {config.scenes}", unit="episode", disable=not progress):
            out.write(json.dumps(record) + "\n")
            out.flush()
            os.fsync(out.fileno())
    return path


def _drop_torn_line(path: Path) -> None:
    """Cut a last line left half-written by a killed run, so appends start on a fresh line."""
    if path.is_file():
        text = path.read_text()
        if text and not text.endswith("\n"):
            path.write_text(text[: text.rfind("\n") + 1])


def _run_episode_job(job: tuple[EvalConfig, dict]) -> dict:
    config, spec = job
    return run_episode(config, spec)


def run_episode(config: EvalConfig, spec: dict) -> dict:
    """One whole episode (explore as the method says, then reorient and place); returns its record."""
    import numpy as np

    from aer.env import AEReorientEnv, EpisodeConfig
    from aer.place import PlaceConfig, place, settle_table
    from aer.policies import heuristic_push, random_push

    episode = EpisodeConfig(num_objects=config.num_objects, asset_set=config.asset_set, max_pushes=config.max_pushes, estimate_grasp_pose=True)
    scene_files = [spec["scene_file"]] if "scene_file" in spec else None
    env = AEReorientEnv(episode, seed=spec.get("seed", 0), scene_files=scene_files)
    rng = np.random.default_rng(spec.get("seed", spec["episode"]))
    try:
        td = env.reset()
        state = env.state
        if not td["done"] and config.method == "none" and state.last_grasp is None:
            env.grasp_now()  # no pushes: the one grasp attempt, if the reset did not make it already
        while not td["done"] and config.method != "none":
            if config.method == "random":
                action = random_push(td["action_mask"], rng)
            else:
                action = heuristic_push(td["height"], td["target_mask"], td["action_mask"], rng)
            td["action"] = action
            td = env.step(td)["next"]
        held = env.task.target_held()
        grasp = state.last_grasp
        placed = None
        if held and grasp is not None and grasp.tcp_in_object is not None:
            model_id = env.task.model_ids[env.task.target_index]
            place_config = PlaceConfig()
            settle = settle_table(model_id, config.asset_set, place_config.intermediate_clearance_m) if config.intermediate_release else None
            placed = place(env.planner, config=place_config, grasp_in_object=grasp.tcp_in_object, settle=settle)
        success = bool(env.task.evaluate()["success"])
        return {
            **spec,
            "method": config.method,
            "success": success,
            "grasp_success": bool(held),
            "visibility_start": round(state.start_visibility, 4),
            "visibility_final_grasp": round(state.visibility, 4),
            "pushes": state.pushes,
            "push_failures": state.pushes_failed,
            "sim_time_s": round(state.sim_time_s + (placed.sim_time_s if placed else 0.0), 2),
            "planning_time_s": round(state.planning_time_s + (placed.planning_time_s if placed else 0.0), 3),
            "end_reason": state.end_reason or (grasp.status if grasp else ""),
            "grasp_status": grasp.status if grasp else None,
            "place_status": placed.status if placed else None,
            "failure_reason": "" if success else (placed.reason if placed else (state.end_reason or (grasp.status if grasp else "no_grasp"))),
        }
    finally:
        env.close()
