"""Branching from a saved state: save a decision point, try several pushes from it, each from an exact
restore of the whole simulation, and get a typed outcome per branch.

Why a restore needs more than ``set_state_dict``: PhysX keeps state that ManiSkill's state dict does not
hold (contact pairs and their caches, friction anchors, sleep and wake counters, the order in which pairs
were found). With ``set_state_dict`` alone the same push from the same saved state differed between
repeats by up to 3.8 visibility points and 6 mm in object positions on YCB piles, and by up to 5 points
from the exact outcome (``results/diagnostics/branching.md``; a prototype saw 0.387 vs 0.263). Neither
putting every body to sleep, parking the objects apart for a step, removing and re-adding the objects,
nor PhysX's enhanced determinism removed it. What does is a *fresh PhysX scene*: every entity (robot
links, objects, table, cameras, lights) is moved, in its original order, into a new ``sapien.Scene`` with
a new ``PhysxCpuSystem`` and the same render system, then the state dict is set (:func:`fresh_physx`,
5-10 ms). Its pushes are bit-identical to rebuilding the whole scene from the pile's scene file and
setting the state dict (about 1 s a branch), in one process and across processes, whatever ran before.

The planner is re-created with the decision point's seed before each branch (its IK restarts and RRT
draws come from seeded C-level generators). Entry point for a replay in a fresh process:
``python -m aer.episode.branching --seed S --actions K`` (prints each branch's outcome as JSON).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from aer.config import check
from aer.episode.config import EpisodeConfig
from aer.episode.perception import Perceiver, Perception
from aer.skills.motion import SuctionMotionPlanner
from aer.skills.push import PushOutcome, push_action
from aer.vision.heightmap import CameraFrame, obstacle_points
from aer_tasks.scene_file import SceneSpec

RestoreMethod = Literal["fresh_physx", "rebuild", "state_dict"]


@dataclass(frozen=True)
class BranchingConfig:
    """How a decision point is restored before each branch."""

    restore: RestoreMethod = "fresh_physx"
    """'fresh_physx': move every entity into a new PhysX scene, then set the state dict (exact, 5-10 ms);
    'rebuild': rebuild the scene from the pile's scene file (``reset(options={"scene": ...})``), then set
    the state dict (exact, the same outcomes, ~1 s); 'state_dict': ``set_state_dict`` alone (cheap but
    not exact: PhysX keeps contact state; for measurements only)."""
    restore_after: bool = True
    """Restore the decision point once more after the last branch, so the caller continues from it."""

    def __post_init__(self):
        check(self.restore in ("fresh_physx", "rebuild", "state_dict"), "restore", f"unknown restore method {self.restore!r}")


@dataclass(frozen=True)
class DecisionPoint:
    """Everything needed to try pushes from one state (plain data and simulator-free arrays)."""

    sim_state: dict
    """``task.get_state_dict()``: poses and velocities of every non-static actor, the robot's root, qpos, qvel."""
    scene: SceneSpec
    """The pile as a scene file (models, poses, target, goal): what the 'rebuild' restore builds first."""
    frame: CameraFrame
    """The top camera's view at the decision point (the push's obstacles come from it)."""
    perception: Perception
    """Heightmaps, target mask, ROI window and action mask at the decision point."""
    visibility: float
    """The target's visibility at the decision point, in [0, 1]."""
    target_id: int
    """The target's per-scene segmentation id."""
    planner_seed: int
    """Seed of the planner re-created before each branch."""


@dataclass(frozen=True)
class BranchOutcome:
    """What one push tried from a decision point did."""

    action: int
    """Flat action index (``aer.geometry.encode_action``: direction, ROI row, ROI column)."""
    push: PushOutcome
    """The push primitive's outcome: status ('ok', 'no_plan_*'), executed length, moved objects, robot time."""
    visibility_before: float
    visibility_after: float
    """Target visibility after the push, in [0, 1] (before's value when the push was unplannable)."""
    changed_cells: int
    """Heightmap cells changed beyond the perception's threshold (``Perceiver.height_change``)."""
    target_seen: bool
    """Whether the target is still in sight after the push."""
    physics_fault: str
    """'' or what blew up (``ClutterEnv.physics_fault``)."""
    object_poses: np.ndarray
    """(N, 7) float32 poses of the task's objects after the push: xyz metres, wxyz quaternion."""
    restore_wall_s: float
    """Wall time of the restore before this branch, seconds."""
    push_wall_s: float
    """Wall time of the push and the look after it, seconds."""

    @property
    def gain(self) -> float:
        """Visibility gain of the push, in [-1, 1]."""
        return self.visibility_after - self.visibility_before

    def summary(self) -> dict:
        """The outcome as JSON-ready values (``object_poses`` as nested lists of exact float32 values)."""
        return {
            "action": self.action, "status": self.push.status, "planner_reason": self.push.reason,
            "sim_time_s": self.push.sim_time_s, "executed_length_m": self.push.executed_length_m,
            "moved": list(self.push.moved), "visibility_before": self.visibility_before,
            "visibility_after": self.visibility_after, "changed_cells": self.changed_cells,
            "target_seen": self.target_seen, "physics_fault": self.physics_fault,
            "object_poses": self.object_poses.tolist(),
        }


class Brancher:
    """Saves decision points of one ``AERClutter-v1`` task and tries pushes from them.

    ``task``: the unwrapped ManiSkill task (``AEReorientEnv.task``); ``episode``: the episode config whose
    perception, push geometry and motion settings the branches use.
    """

    def __init__(self, task, episode: EpisodeConfig, config: BranchingConfig = BranchingConfig(), perceiver: Perceiver | None = None):
        self.task, self.episode, self.config = task, episode, config
        self.perceiver = perceiver if perceiver is not None else Perceiver(episode.perception)

    def save(self, planner_seed: int) -> DecisionPoint:
        """The current state as a decision point (one top-camera render, ~0.1 s). Refused while the cup
        holds something (the hold drive is not part of the state)."""
        if self.task.agent.attached() is not None:
            raise RuntimeError("cannot save a decision point while the suction cup holds an object")
        frame, target_id, perception = self._look()
        return DecisionPoint(
            sim_state=copy.deepcopy(self.task.get_state_dict()), scene=self.task.current_scene(), frame=frame,
            perception=perception, visibility=float(self.task.target_visibility().visibility), target_id=target_id,
            planner_seed=int(planner_seed),
        )

    def restore(self, point: DecisionPoint, method: RestoreMethod | None = None) -> float:
        """Put the simulation back in ``point``'s state (``method``: the config's unless given). Returns the
        wall time, seconds."""
        method = method or self.config.restore
        start = time.perf_counter()
        self.task.agent.release()
        if method == "rebuild":
            self.task.reset(options={"scene": point.scene.to_json()})
        elif method == "fresh_physx":
            fresh_physx(self.task)
        self.task.set_state_dict(copy.deepcopy(point.sim_state))
        return time.perf_counter() - start

    def try_push(self, point: DecisionPoint, action: int) -> BranchOutcome:
        """Restore ``point`` and execute push ``action`` (a valid index of its action mask) from it."""
        if point.perception.action_mask is None or not point.perception.action_mask.reshape(-1)[action]:
            raise ValueError(f"action {action} is not a valid push at this decision point")
        restore_s = self.restore(point)
        start = time.perf_counter()
        planner = SuctionMotionPlanner(self.task, self.episode.motion, seed=point.planner_seed)
        outcome = push_action(
            planner, action, point.perception.window, config=self.episode.perception.action_mask.push,
            observe_qpos=self.task.agent.keyframes["observe"].qpos, obstacles=obstacle_points(point.frame, self.task.robot_seg_ids),
        )
        visibility, changed, seen = point.visibility, 0, point.perception.target_seen
        if outcome.swept:  # an unplannable push never moved the arm: the view is the decision point's
            _, _, after = self._look()
            visibility = float(self.task.target_visibility().visibility)
            changed, seen = self.perceiver.height_change(point.perception, after), after.target_seen
        return BranchOutcome(
            action=int(action), push=outcome, visibility_before=point.visibility, visibility_after=visibility,
            changed_cells=int(changed), target_seen=bool(seen), physics_fault=self.task.physics_fault(),
            object_poses=object_poses(self.task), restore_wall_s=restore_s, push_wall_s=time.perf_counter() - start,
        )

    def branch(self, point: DecisionPoint, actions: list[int]) -> list[BranchOutcome]:
        """Try each of ``actions`` from ``point`` (each from a restore); with ``restore_after`` the task is
        left in ``point``'s state."""
        outcomes = [self.try_push(point, a) for a in actions]
        if self.config.restore_after:
            self.restore(point)
        return outcomes

    def _look(self) -> tuple[CameraFrame, int, Perception]:
        obs = self.task.get_obs(info={})
        frame = CameraFrame.from_observation(obs)
        target_id = int(obs["extra"]["target_seg_id"])
        return frame, target_id, self.perceiver.perceive(frame, target_id)


def fresh_physx(task) -> None:
    """Move every entity of ``task``'s (CPU, single) scene, in order, into a new ``sapien.Scene`` with a
    new ``PhysxCpuSystem`` (same timestep, the global PhysX config ManiSkill set) and the old render system.

    PhysX state that no state dict holds (contact pairs, caches, friction anchors, sleep state) is gone;
    per-scene ids, segmentation ids and render bodies stay. The caller sets the state dict afterwards
    (poses and velocities are those of the moment of the move). Refused while a hold drive exists.
    """
    import sapien
    from sapien import physx

    if task.scene.gpu_sim_enabled or len(task.scene.sub_scenes) != 1:
        raise NotImplementedError("fresh_physx needs the CPU sim with one scene")
    if task.agent.attached() is not None:
        raise RuntimeError("release the held object before a fresh PhysX scene (its drive is not moved)")
    old = task.scene.sub_scenes[0]
    entities = list(old.entities)
    ids = [e.per_scene_id for e in entities]
    for entity in entities:
        entity.remove_from_scene()
    system = physx.PhysxCpuSystem()
    system.timestep = old.physx_system.timestep
    new = sapien.Scene([system, old.render_system])
    for entity in entities:
        new.add_entity(entity)
    if [e.per_scene_id for e in entities] != ids:
        raise RuntimeError("moving the entities to a fresh PhysX scene changed their per-scene ids")
    task.scene.sub_scenes[0] = new
    task.scene.px = system


def object_poses(task) -> np.ndarray:
    """(N, 7) float32 poses of ``task``'s objects: xyz metres, wxyz quaternion."""
    return np.stack([o.pose.raw_pose[0].numpy() for o in task.objects]).astype(np.float32)


def valid_actions(point: DecisionPoint, count: int, rng: np.random.Generator) -> list[int]:
    """``count`` distinct valid pushes of ``point`` drawn uniformly (fewer if fewer are valid)."""
    valid = np.flatnonzero(point.perception.action_mask.reshape(-1))
    return [int(a) for a in rng.choice(valid, size=min(count, len(valid)), replace=False)]


def replay(seed: int, *, actions: int = 2, repeat_first: bool = True, num_objects: int = 6, asset_set: str = "proxy",
           restore: RestoreMethod = "fresh_physx") -> list[dict]:
    """A fresh env on pile ``seed`` (the first that needs a push from there), one decision point at its
    start, ``actions`` valid pushes drawn with ``numpy.random.default_rng(seed)`` tried from it (the first
    once more at the end with ``repeat_first``). Returns each branch's :meth:`BranchOutcome.summary`."""
    from aer.episode.env import AEReorientEnv
    from aer_tasks.clutter import ClutterConfig

    config = EpisodeConfig(task=ClutterConfig(num_objects=num_objects, asset_set=asset_set), skip_solved_scenes=True)
    env = AEReorientEnv(config, seed=seed)
    try:
        env.reset()
        brancher = Brancher(env.task, config, BranchingConfig(restore=restore), env.perceiver)
        point = brancher.save(planner_seed=seed)
        chosen = valid_actions(point, actions, np.random.default_rng(seed))
        return [o.summary() for o in brancher.branch(point, chosen + chosen[:1] * repeat_first)]
    finally:
        env.close()


def main(args: list[str] | None = None) -> None:
    """``python -m aer.episode.branching --seed S [--actions K] [--num-objects N] [--asset-set proxy]
    [--restore fresh_physx]``: print :func:`replay`'s outcomes as one JSON list."""
    import argparse
    import json

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--actions", type=int, default=2)
    parser.add_argument("--num-objects", type=int, default=6)
    parser.add_argument("--asset-set", default="proxy")
    parser.add_argument("--restore", default="fresh_physx", choices=["fresh_physx", "rebuild", "state_dict"])
    ns = parser.parse_args(args)
    outcomes = replay(ns.seed, actions=ns.actions, num_objects=ns.num_objects, asset_set=ns.asset_set, restore=ns.restore)
    print(json.dumps(outcomes))


if __name__ == "__main__":
    main()
