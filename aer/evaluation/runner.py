"""Evaluation: run a method on a scene set, one episode per fresh worker process, one JSONL line each.

Reproducibility and isolation: every episode runs in its own fresh Python process
(``python -m aer.evaluation.runner``), ``workers`` of them at a time on this machine or as Ray tasks on a
cluster (``backend``; :mod:`aer.jobs`). A process that crashes (a segfault in the simulator or planner) or
runs past ``episode_timeout_s`` is recorded as an errored episode and the run goes on; a multiprocessing
pool would instead wait forever for a task whose worker died. Only this driver writes the records, and only
one driver per JSONL (:func:`aer.rundir.sole_writer`). Resumability: each finished episode is appended (and flushed) to
``<out_dir>/<method>__<scenes>.jsonl`` (``random-<N>obj`` for random piles of N objects); a rerun skips the episodes already there, so an interrupted
evaluation loses at most the episodes in flight and never repeats one.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from aer import seeds
from aer.config import check
from aer.episode.config import EpisodeConfig
from aer.episode.lookahead import LookaheadConfig
from aer.jobs import BackendConfig
from aer.rundir import code_version, cpu_model, sole_writer
from aer.skills.place import PlaceConfig
from aer_tasks.scene_sets import scene_set_paths, shipped_scene_sets

METHODS = ("none", "random", "heuristic", "learned", "lookahead")
"""The compared methods (the paper's Table 1 rows, and the privileged lookahead: ``aer.episode.lookahead``)."""
PRIVILEGED = ("lookahead",)
"""Methods that use the simulator as a model (a real robot cannot): their records and table rows say so."""
MACHINE_FIELDS = frozenset({"commit", "cpu", "planning_time_s", "wall_time_s", "lookahead_wall_s", "lookahead_wall_s_per_decision"})
"""Record fields that measure the machine or the checkout, not the episode (a replay compares the rest)."""


@dataclass(frozen=True)
class EvalConfig:
    """What to evaluate, on which scenes, and where the records go."""

    method: Literal["none", "random", "heuristic", "learned", "lookahead"] = "none"
    """'none' (ReorientBot-style: grasp, reorient, place); 'random', 'heuristic' or 'learned' (the FCN in
    ``model``) pushes when the grasp fails; 'lookahead' (PRIVILEGED: the simulator as a model) tries
    ``lookahead.candidates`` pushes from each saved state and executes the best."""
    scenes: str = "random"
    """'random' (``episodes`` seeds from ``first_seed``), a shipped scene set ('challenging': the paper
    protocol's 6; 'challenging30', 'occluded' and their validation twins '..._val': ``tasks/scenes``), or a
    folder of scene files."""
    episodes: int = 100
    """Episodes with ``scenes: random`` (scene files: one episode per file)."""
    first_seed: int = seeds.TABLE1.first
    """First seed of the random scenes (Table 1's range, ``aer.seeds.TABLE1``; training and validation use others)."""
    workers: int = 1
    """Worker processes (one fresh process per episode) with the local backend."""
    backend: BackendConfig = field(default_factory=BackendConfig)
    """Where the episodes run: this machine ('local') or a Ray cluster ('ray'; ``aer.jobs``)."""
    episode: EpisodeConfig = field(default_factory=lambda: EpisodeConfig(estimate_grasp_pose=True))
    """The episode (the task's pile and asset set, the push budget, perception, skills); the grasp pose is
    estimated, since placing needs it."""
    place: PlaceConfig = field(default_factory=PlaceConfig)
    """Reorientation and place of the grasped target."""
    intermediate_release: bool = True
    """Allow the place's intermediate release (needs the class's settle table, built once and cached)."""
    lookahead: LookaheadConfig = field(default_factory=LookaheadConfig)
    """Candidates per decision of ``method: lookahead``."""
    model: Path = Path("results/learned/model.pt")
    """The trained FCN (``model.pt`` of a training run) for ``method: learned``."""
    out_dir: Path = Path("results/eval")
    """Folder of the JSONL files."""
    video_episodes: tuple[int, ...] = ()
    """Episode indices to film: ``<out_dir>/videos/<method>__<scenes>__epNNN.mp4``, the overview camera with
    the top view and each chosen push beside it. Filming renders only; the records stay the same."""
    video_every: int = 5
    """Video frame every this many control steps (20 per simulated second)."""
    episode_timeout_s: float = 1800.0
    """An episode's process still running after this long is killed and recorded as an error, seconds."""

    def __post_init__(self):
        check(self.method in METHODS, "method", f"must be one of {', '.join(METHODS)}, got {self.method!r}")
        check(self.episodes >= 1 and self.workers >= 1, "episodes", "episodes and workers must be at least 1")
        check(self.episode.estimate_grasp_pose, "episode.estimate_grasp_pose", "must be true: placing needs the grasp in the object's frame")
        check(self.video_every >= 1, "video_every", "must be at least 1")
        if self.method == "learned":
            check(Path(self.model).is_file(), "model", f"no model file {self.model}: train one (scripts/train.py) or pass --model")
        if self.scenes != "random" and not self.shipped_scenes:
            check(Path(self.scenes).is_dir(), "scenes", f"must be 'random', a shipped set ({', '.join(shipped_scene_sets())}) or a folder, got {self.scenes!r}")

    @property
    def shipped_scenes(self) -> bool:
        """Whether ``scenes`` names a shipped scene set."""
        return self.scenes in shipped_scene_sets()

    @property
    def scenes_slug(self) -> str:
        """The scene set in file names (``<method>__<slug>.jsonl``): 'random-<N>obj' (random piles carry
        their object count), or the scene set's (folder's) name."""
        if self.scenes == "random":
            return f"random-{self.episode.task.num_objects}obj"
        return self.scenes if self.shipped_scenes else Path(self.scenes).name

    @property
    def scenes_label(self) -> str:
        """What records name the scene set: 'random', or the scene set's (folder's) name."""
        return self.scenes if self.scenes == "random" else self.scenes_slug

    @property
    def jsonl_path(self) -> Path:
        return self.out_dir / f"{self.method}__{self.scenes_slug}.jsonl"

    def video_path(self, episode: int) -> Path:
        return self.out_dir / "videos" / f"{self.method}__{self.scenes_slug}__ep{episode:03d}.mp4"

    def strip_path(self, episode: int) -> Path:
        """The filmed episode's push strip (Fig. 8 style: the top view before each push, the push drawn, and after the last)."""
        return self.video_path(episode).with_name(self.video_path(episode).stem + "_pushes.png")


def episode_specs(config: EvalConfig) -> list[dict]:
    """One dict per episode: ``{"episode": i, "seed": s}`` or ``{"episode": i, "scene_file": path}``."""
    if config.scenes == "random":
        return [{"episode": i, "seed": config.first_seed + i} for i in range(config.episodes)]
    if config.shipped_scenes:
        files = scene_set_paths(config.scenes)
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
    """Run the pending episodes of ``config`` and append their records; returns the JSONL path.

    Raises :class:`ConfigError` before the first episode when a scene file or the model does not load,
    or the scene folder is empty (:func:`aer.evaluation.errors.check_inputs`), and when another run is
    writing the same JSONL (:func:`aer.rundir.sole_writer`)."""
    from aer.evaluation.errors import check_inputs

    check_inputs(episode_specs(config), config.scenes, config.model if config.method == "learned" else None)
    path = config.jsonl_path
    with sole_writer(path):
        _drop_torn_line(path)
        done = finished_episodes(path)
        pending = [spec for spec in episode_specs(config) if spec["episode"] not in done]
        _run_pending(config, pending, path, progress)
    return path


def _run_pending(config: EvalConfig, pending: list[dict], path: Path, progress: bool) -> None:
    """Run ``pending`` episodes (``config.backend``: ``aer.jobs``), appending each record to ``path`` as it
    ends; an episode whose process failed gets an error record, one lost with its Ray node gets none (a
    rerun runs it)."""
    import logging

    from aer.config import to_dict
    from aer.jobs import run_jobs

    commit, cpu = code_version(), cpu_model()
    jobs = [{"config": to_dict(config), "spec": spec} for spec in pending]
    lost = 0
    with path.open("a") as out:
        for done in run_jobs("aer.evaluation.runner", jobs, workers=config.workers, backend=config.backend, timeout_s=config.episode_timeout_s,
                             asset_set=config.episode.task.asset_set, progress=f"{config.method} on {config.scenes}" if progress else ""):
            if done.lost:
                lost += 1
                continue
            spec = done.job["spec"]
            record = done.result if done.result is not None else _error_record(config, spec, done.error, done.stderr)
            out.write(json.dumps({**record, "commit": commit, "cpu": cpu}) + "\n")
            out.flush()
            os.fsync(out.fileno())
    if lost:
        logging.getLogger("aer").warning("%d episode(s) lost with their Ray node: run the same command again to run them", lost)


def _error_record(config: EvalConfig, spec: dict, error: str, detail: str) -> dict:
    """The record of an episode that raised ``error`` (a failure with no measures); ``detail`` (the worker's
    stderr) goes to ``errors.log`` beside the records."""
    with (config.out_dir / "errors.log").open("a") as log:
        log.write(f"episode {spec}: {error}\n{detail}\n")
    return {**spec, "scenes": config.scenes_label, "num_objects": config.episode.task.num_objects, "method": config.method,
            "success": False, "grasp_success": False, "error": error, "failure_reason": f"error: {error}"}


def _drop_torn_line(path: Path) -> None:
    """Cut a last line left half-written by a killed run, so appends start on a fresh line."""
    if path.is_file():
        text = path.read_text()
        if text and not text.endswith("\n"):
            path.write_text(text[: text.rfind("\n") + 1])


def run_episode(config: EvalConfig, spec: dict) -> dict:
    """One whole episode (explore as the method says, then reorient and place); returns its record."""
    import numpy as np

    from aer.episode.env import AEReorientEnv
    from aer.evaluation.video import FrameRecorder, write_strip

    scene_files = [spec["scene_file"]] if "scene_file" in spec else None
    filmed = spec["episode"] in config.video_episodes
    env = AEReorientEnv(config.episode, seed=spec.get("seed", 0), scene_files=scene_files, render_mode="rgb_array" if filmed else None,
                        place=config.place)
    recorder = env.on_robot_step = FrameRecorder(env.task, every=config.video_every) if filmed else None
    if filmed:
        env.on_pushed = lambda: _show_decision(env, recorder, None, f"after push {env.state.pushes}: visibility {env.state.visibility:.0%}")
    rng = np.random.default_rng(spec.get("seed", spec["episode"]))
    try:
        td = env.reset()
        cost = _explore(env, td, config, rng, recorder)
        placed = env.place_held_target(config.intermediate_release)
        if recorder is not None:
            recorder.capture()
            recorder.write(config.video_path(spec["episode"]))
            if len(recorder.strip) > 1:
                write_strip(recorder.strip, config.strip_path(spec["episode"]))
        return {**_record(env, config, spec, placed), **_lookahead_cost(cost)}
    finally:
        env.close()


def _explore(env, td, config: EvalConfig, rng, recorder):
    """Push as ``config.method`` says until the episode ends (``none``: the one grasp attempt only);
    returns the lookahead's cost (``aer.episode.lookahead.LookaheadCost``) for ``lookahead``, else None."""
    from aer.episode.lookahead import Lookahead
    from aer.learning.policies import heuristic_push, learned_push, random_push

    method, state = config.method, env.state
    if method == "learned":
        from aer.learning.model_io import load_model

        net = load_model(config.model)
    lookahead = Lookahead(env, config.lookahead, rng) if method == "lookahead" else None
    _show_decision(env, recorder, None, f"start: visibility {state.visibility:.0%}")
    if method == "none" and state.last_grasp is None and state.perception.target_seen:
        env.grasp_now()  # no pushes: the one grasp attempt, if the reset did not make it (also when no push is valid)
    while not td["done"] and method != "none":
        if method == "random":
            action = random_push(td["action_mask"], rng)
        elif method == "learned":
            action = learned_push(net, td["height"], td["target_mask"], td["action_mask"])
        elif method == "lookahead":
            action = lookahead(td["action_mask"].numpy())
        else:
            action = heuristic_push(td["height"], td["target_mask"], td["action_mask"], rng)
        _show_decision(env, recorder, int(action), f"push {state.pushes + 1}: visibility {state.visibility:.0%}")
        td["action"] = action
        td = env.step(td)["next"]
    return None if lookahead is None else lookahead.cost


def _lookahead_cost(cost) -> dict:
    """The record's fields for the lookahead's cost (none for the other methods)."""
    if cost is None:
        return {}
    per_decision = cost.wall_s / cost.decisions if cost.decisions else 0.0
    return {"privileged": True, "lookahead_decisions": cost.decisions, "lookahead_branches": cost.branches,
            "lookahead_wall_s": round(cost.wall_s, 2), "lookahead_wall_s_per_decision": round(per_decision, 2),
            "lookahead_sim_time_s": round(cost.sim_time_s, 2)}


def _show_decision(env, recorder, action: int | None, caption: str) -> None:
    """Show the top view with push ``action`` drawn beside the video from now on, and keep it for the
    episode's strip; with ``action`` None (the start, the view after a push) it stays in the strip only if
    no push follows."""
    if recorder is None or not env.state.perception.target_seen:
        return
    from aer.evaluation.video import push_panel

    recorder.show(push_panel(env.state.perception, action, env.config.push.length_m, caption), provisional=action is None)


def _record(env, config: EvalConfig, spec: dict, placed) -> dict:
    state, grasp = env.state, env.state.last_grasp
    success = bool(env.task.evaluate()["success"])
    not_placed = None if placed else _no_place_reason(env)
    if config.shipped_scenes:  # a shipped file: its name, not this machine's install path
        spec = {**spec, "scene_file": Path(spec["scene_file"]).name}
    return {
        **spec,
        "scenes": config.scenes_label,
        "num_objects": len(env.task.model_ids),
        "target_model": env.task.model_ids[env.task.target_index],
        "method": config.method,
        **({"model": str(config.model)} if config.method == "learned" else {}),
        "success": success,
        "grasp_success": bool(env.task.target_held() or (placed is not None)),
        "visibility_start": round(state.start_visibility, 4),
        "visibility_final_grasp": round(state.visibility, 4),
        "pushes": state.pushes,
        "max_pushes": env.config.max_pushes,
        "push_failures": state.push_failures,
        "ineffective_pushes": state.ineffective_pushes,
        "push_gains": [round(g, 4) for g in state.push_gains],
        "unplannable_pushes": state.unplannable_pushes,
        "max_unplannable_pushes": env.config.max_unplannable_pushes,
        "unplannable_radius_m": env.config.unplannable_radius_m,
        "sim_time_s": round(state.sim_time_s + (placed.sim_time_s if placed else 0.0), 2),
        "planning_time_s": round(state.planning_time_s + (placed.planning_time_s if placed else 0.0), 3),
        "end_reason": state.end_reason or (grasp.status if grasp else ""),
        "grasp_status": grasp.status if grasp else None,
        "place_status": placed.status if placed else not_placed,
        "pose_appearance": state.pose_appearance,
        "goal_distance_m": round(placed.goal_distance_m, 4) if placed else None,
        "goal_angle_deg": round(placed.goal_angle_deg, 1) if placed else None,
        "failure_reason": "" if success else (placed.reason if placed else (not_placed or _grasp_failure(state.end_reason, grasp))),
    }


def _grasp_failure(end_reason: str, grasp) -> str:
    """Why an episode whose target was not held failed: its end reason with the last grasp attempt's status
    and reason (e.g. 'visible_but_grasp_failed: no_plan: approach: ...'), or what of them there is."""
    attempt = f"{grasp.status}: {grasp.reason}" if grasp is not None and not grasp.ok else ""
    return ": ".join(part for part in (end_reason, attempt) if part) or "no_grasp"


def _no_place_reason(env) -> str | None:
    """Why a held target was not placed ('pose_estimation_failed': neither the grasp-time estimate nor the
    one in the cup gave the grasp in the object's frame); None when the target is not held."""
    grasp = env.state.last_grasp
    if env.task.target_held() and grasp is not None and grasp.tcp_in_object is None:
        return "pose_estimation_failed"
    return None


if __name__ == "__main__":  # one episode in this fresh process: python -m aer.evaluation.runner '{"config": ..., "spec": ...}'
    import sys

    from aer.config import from_dict

    job = json.loads(sys.argv[1])
    from aer.jobs import print_result

    print_result(run_episode(from_dict(EvalConfig, job["config"], source="evaluation job"), job["spec"]))
