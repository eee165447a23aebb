"""Branching from a saved state: save a decision point, try several pushes from it, each from an exact
restore of the whole simulation, and get a typed outcome per branch that labels every object.

A restore is exact (``aer_tasks.physx_state``: every entity moved into a fresh PhysX scene, then the
state dict set; 5-10 ms), and the planner is re-seeded with the decision point's seed before each branch
(its IK restarts and RRT draws come from seeded C-level generators). The env does the same before each of
its pushes (``AEReorientEnv.decision_seed``), so a branch from a decision point saved in an episode *is*
the push the episode would execute there, bit for bit.

Each branch records every object's view before and after the push (:class:`ObjectViews`: pose, visible
and alone pixels) and the heightmap change in every object's ROI: one push labels up to N
(state, push, target) examples (``aer.pushdata.labels``). Alone counts are re-measured only for objects
whose pose changed; visible counts come from the RGB-D camera's segmentation, which equals the visibility
camera's tiles pixel for pixel on this machine's CPU (on CI's, an edge pixel in ~4,000 differed once: the env's
visibility and a branch's agree to a pixel or two, the poses bit for bit). Entry point for a replay in a fresh process:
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
from aer.episode.moves import look, pick, push_at_decision
from aer.episode.perception import Perceiver, Perception
from aer.geometry import RoiWindow, roi_window
from aer.skills.grasp import GraspOutcome
from aer.skills.motion import SuctionArm
from aer.skills.push import FreeMotion, PushOutcome
from aer.vision.heightmap import CameraFrame, obstacle_points
from aer_tasks.physx_state import canonical_state, restore_state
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
    alone_reuse_m: float = 0.001
    """An object other than the target that moved less than this (and turned less than ``alone_reuse_deg``)
    keeps its alone count from before the push instead of a new picture, metres (a push jostles most of
    a pile by fractions of a millimetre; the error this makes in the relabelled visibilities is not
    measured yet).
    The target's alone count is re-measured whenever its pose changed at all: its visibility is exact."""
    alone_reuse_deg: float = 0.5
    """See ``alone_reuse_m``, degrees."""
    free_motion: FreeMotion = "simulated"
    """'simulated': each branch is the env's push, bit for bit; 'teleported': the arm's two moves through
    free space are not simulated (``aer.skills.push``), a fidelity trade for labels a minute measured in
    ``studies/teleport/report.md``."""

    def __post_init__(self):
        check(self.restore in ("fresh_physx", "rebuild", "state_dict"), "restore", f"unknown restore method {self.restore!r}")
        check(self.free_motion in ("simulated", "teleported"), "free_motion", f"must be 'simulated' or 'teleported', got {self.free_motion!r}")
        check(self.alone_reuse_m >= 0 and self.alone_reuse_deg >= 0, "alone_reuse_m", "reuse tolerances must be >= 0")


@dataclass(frozen=True)
class ObjectViews:
    """Every object of the pile as the top camera sees it at one moment (object order: ``task.objects``)."""

    poses: np.ndarray
    """(N, 7) float32: xyz metres, wxyz quaternion."""
    visible: np.ndarray
    """(N,) int64 pixels of each object in the top view."""
    alone: np.ndarray
    """(N,) int64 pixels of each object with every other body hidden (0 where ``visible`` is 0)."""

    @property
    def visibility(self) -> np.ndarray:
        """(N,) float64 visible / alone in [0, 1] (0 where the object is out of sight), as the task's reading."""
        return visibilities(self.visible, self.alone)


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
    """Heightmaps, target mask, ROI window and action mask at the decision point (the episode's target)."""
    objects: ObjectViews
    """Every object's pose, visible and alone pixels."""
    object_masks: np.ndarray
    """(N, 448, 448) bool: cells whose top-most point is each object."""
    windows: tuple[RoiWindow | None, ...]
    """Each object's ROI (None for an object out of sight)."""
    obstacles: np.ndarray
    """(K, 3) world points the pushes' approach avoids (the frame's cloud without the robot), metres."""
    target_id: int
    """The target's per-scene segmentation id."""
    target_index: int
    """The target's index in the task's objects."""
    planner_seed: int
    """Seed of the planner before each branch (``AEReorientEnv.decision_seed`` for an episode's decision)."""

    @property
    def visibility(self) -> float:
        """The target's visibility at the decision point, in [0, 1]."""
        return float(self.objects.visibility[self.target_index])


@dataclass(frozen=True)
class BranchOutcome:
    """What one push tried from a decision point did."""

    action: int
    """Flat action index (``aer.geometry.encode_action``: direction, ROI row, ROI column)."""
    push: PushOutcome
    """The push primitive's outcome: status ('ok', 'no_plan_*'), executed length, moved objects, robot time."""
    target_index: int
    before: ObjectViews
    after: ObjectViews
    """Every object after the push (the decision point's views when the push was unplannable)."""
    changed_cells: np.ndarray
    """(N,) int64 heightmap cells changed beyond the threshold in each object's ROI
    (``Perceiver.height_change_around``; 0 for an object out of sight before the push)."""
    target_seen: bool
    """Whether the target is still in sight after the push."""
    physics_fault: str
    """'' or what blew up (``ClutterEnv.physics_fault``)."""
    sim_state_after: dict
    """``task.get_state_dict()`` right after the push (before any grasp)."""
    grasp: GraspOutcome | None
    """The grasp of the target tried after the push (``Brancher.try_push(..., then_grasp=True)``), or None."""
    restore_wall_s: float
    """Wall time of the restore before this branch, seconds."""
    push_wall_s: float
    """Wall time of the push and the look after it, seconds."""
    look_wall_s: float = 0.0
    """Of ``push_wall_s``, the look after the push: render, perception, every object's view and change, seconds."""

    @property
    def visibility_before(self) -> float:
        return float(self.before.visibility[self.target_index])

    @property
    def visibility_after(self) -> float:
        """The target's visibility after the push, in [0, 1]."""
        return float(self.after.visibility[self.target_index])

    @property
    def gain(self) -> float:
        """The target's visibility gain, in [-1, 1]."""
        return self.visibility_after - self.visibility_before

    @property
    def object_poses(self) -> np.ndarray:
        """(N, 7) float32 poses of the objects after the push."""
        return self.after.poses

    def summary(self) -> dict:
        """The outcome as JSON-ready values (poses as nested lists of exact float32 values)."""
        return {
            "action": self.action, "status": self.push.status, "planner_reason": self.push.reason,
            "sim_time_s": self.push.sim_time_s, "executed_length_m": self.push.executed_length_m,
            "moved": list(self.push.moved), "visibility_before": self.visibility_before,
            "visibility_after": self.visibility_after, "visible_after": self.after.visible.tolist(),
            "alone_after": self.after.alone.tolist(), "changed_cells": self.changed_cells.tolist(),
            "target_seen": self.target_seen, "physics_fault": self.physics_fault,
            "grasp": None if self.grasp is None else self.grasp.status, "object_poses": self.object_poses.tolist(),
        }


class Brancher:
    """Saves decision points of one ``AERClutter-v1`` task and tries pushes from them.

    ``task``: the unwrapped ManiSkill task (``AEReorientEnv.task``); ``episode``: the episode config whose
    perception, push geometry, grasp and motion settings the branches use. The brancher plans with a
    planner of its own (an episode's planner may film its steps).
    """

    def __init__(self, task, episode: EpisodeConfig, config: BranchingConfig = BranchingConfig(), perceiver: Perceiver | None = None):
        self.task, self.episode, self.config = task, episode, config
        self.perceiver = perceiver if perceiver is not None else Perceiver(episode.perception, episode.push)
        self.planner = SuctionArm(task, episode.motion)

    def save(self, planner_seed: int) -> DecisionPoint:
        """The current state as a decision point (one top-camera render and every object's alone picture,
        ~0.5-1 s). Refused while the cup holds something (the hold drive is not part of the state)."""
        if self.task.agent.attached() is not None:
            raise RuntimeError("cannot save a decision point while the suction cup holds an object")
        view = look(self.task, self.perceiver)
        frame, target_id, perception = view.frame, view.target_id, view.perception
        ids = [int(o._objs[0].per_scene_id) for o in self.task.objects]
        masks = np.stack([perception.maps.mask_of(i) for i in ids])
        return DecisionPoint(
            sim_state=copy.deepcopy(self.task.get_state_dict()), scene=self.task.current_scene(), frame=frame, perception=perception,
            objects=self._views(frame, [None] * len(ids)), object_masks=masks, windows=tuple(roi_window(m) for m in masks),
            obstacles=obstacle_points(frame, self.task.robot_seg_ids), target_id=target_id, target_index=int(self.task.target_index),
            planner_seed=int(planner_seed),
        )

    def restore(self, point: DecisionPoint, method: RestoreMethod | None = None) -> float:
        """Put the simulation back in ``point``'s state (``method``: the config's unless given). Returns the
        wall time, seconds."""
        method = method or self.config.restore
        start = time.perf_counter()
        self.task.agent.release()
        if method == "fresh_physx":
            restore_state(self.task, point.sim_state)
        else:
            if method == "rebuild":
                self.task.reset(options={"scene": point.scene.to_json()})
            self.task.set_state_dict(canonical_state(self.task, point.sim_state))
        return time.perf_counter() - start

    def try_push(self, point: DecisionPoint, action: int, then_grasp: bool = False) -> BranchOutcome:
        """Restore ``point`` and execute push ``action`` (a valid index of its action mask) from it; with
        ``then_grasp``, try to grasp the target afterwards as the env does (the arm goes back to observe
        if that fails), leaving the task in the state after the attempt."""
        if point.perception.action_mask is None or not point.perception.action_mask.reshape(-1)[action]:
            raise ValueError(f"action {action} is not a valid push at this decision point")
        restore_s = self.restore(point)
        start = time.perf_counter()
        outcome = push_at_decision(self.planner, action, point.perception.window, episode=self.episode, obstacles=point.obstacles,
                                   planner_seed=point.planner_seed, free_motion=self.config.free_motion)
        after, changed, seen, view = point.objects, np.zeros(len(point.object_masks), np.int64), point.perception.target_seen, None
        looked = time.perf_counter()
        if outcome.swept:  # an unplannable push never moved the arm: the view is the decision point's
            view = look(self.task, self.perceiver)
            after = self._views(view.frame, reusable_alone(point.objects, object_poses(self.task), point.target_index, self.config))
            changed = np.array([
                self.perceiver.height_change_around(point.perception.maps, mask, window, view.perception.maps)
                for mask, window in zip(point.object_masks, point.windows)
            ], np.int64)
            seen = view.perception.target_seen
        look_s = time.perf_counter() - looked
        state_after, fault = copy.deepcopy(self.task.get_state_dict()), self.task.physics_fault()
        grasp_start = time.perf_counter()
        grasped = None
        if then_grasp and view is not None and seen and not fault:  # the pick as the env's after its push
            grasped = pick(self.planner, view, episode=self.episode, planner_seed=point.planner_seed).grasp
        grasp_s = time.perf_counter() - grasp_start
        return BranchOutcome(
            action=int(action), push=outcome, target_index=point.target_index, before=point.objects, after=after,
            changed_cells=changed, target_seen=bool(seen), physics_fault=fault, sim_state_after=state_after, grasp=grasped,
            restore_wall_s=restore_s, push_wall_s=time.perf_counter() - start - (grasp_s if grasped is not None else 0.0), look_wall_s=look_s,
        )

    def branch(self, point: DecisionPoint, actions: list[int]) -> list[BranchOutcome]:
        """Try each of ``actions`` from ``point`` (each from a restore); with ``restore_after`` the task is
        left in ``point``'s state."""
        outcomes = [self.try_push(point, a) for a in actions]
        if self.config.restore_after:
            self.restore(point)
        return outcomes

    def _views(self, frame: CameraFrame, known_alone: list[int | None]) -> ObjectViews:
        readings = self.task.object_visibilities(frame.segmentation, known_alone)
        return ObjectViews(
            poses=object_poses(self.task), visible=np.array([r.visible_pixels for r in readings], np.int64),
            alone=np.array([r.alone_pixels for r in readings], np.int64),
        )


def visibilities(visible: np.ndarray, alone: np.ndarray) -> np.ndarray:
    """(..., N) visible and alone pixels -> (..., N) float64 visibility (0 where alone is 0), as the task's."""
    visible, alone = np.asarray(visible, np.float64), np.asarray(alone, np.float64)
    return np.divide(visible, alone, out=np.zeros_like(visible), where=alone > 0)


def reusable_alone(before: ObjectViews, now: np.ndarray, target_index: int, config: BranchingConfig) -> list[int | None]:
    """Each object's alone count of ``before`` where it still holds for poses ``now`` (N, 7), else None:
    the target's only when its pose is bit-identical, the others' within the config's tolerances."""
    moved_m = np.linalg.norm(now[:, :3].astype(np.float64) - before.poses[:, :3], axis=1)
    dots = np.abs(np.sum(now[:, 3:].astype(np.float64) * before.poses[:, 3:], axis=1))
    turned_deg = np.degrees(2 * np.arccos(np.clip(dots, 0.0, 1.0)))
    same = np.all(now == before.poses, axis=1)
    close = (moved_m < config.alone_reuse_m) & (turned_deg < config.alone_reuse_deg)
    close[target_index] = same[target_index]
    return [int(a) if (ok and a > 0) else None for ok, a in zip(close | same, before.alone)]


def object_poses(task) -> np.ndarray:
    """(N, 7) float32 poses of ``task``'s objects: xyz metres, wxyz quaternion."""
    return np.stack([o.pose.raw_pose[0].numpy() for o in task.objects]).astype(np.float32)


def valid_actions(point: DecisionPoint, count: int, rng: np.random.Generator, mask: np.ndarray | None = None) -> list[int]:
    """``count`` distinct valid pushes of ``point`` (or of ``mask``, a flat bool subset of its action mask)
    drawn uniformly (fewer if fewer are valid)."""
    valid = np.flatnonzero(point.perception.action_mask.reshape(-1) if mask is None else np.asarray(mask).reshape(-1))
    return [int(a) for a in rng.choice(valid, size=min(count, len(valid)), replace=False)]


def replay(seed: int, *, actions: int = 2, repeat_first: bool = True, num_objects: int = 6, asset_set: str = "proxy",
           restore: RestoreMethod = "fresh_physx") -> list[dict]:
    """A fresh env on pile ``seed`` (the first that needs a push from there), one decision point at its
    start, ``actions`` valid pushes drawn with ``numpy.random.default_rng(seed)`` tried from it (with
    ``repeat_first``, the first of them that swept is tried once more at the end). Returns each branch's
    :meth:`BranchOutcome.summary`."""
    from aer.episode.env import AEReorientEnv
    from aer_tasks.clutter import ClutterConfig

    config = EpisodeConfig(task=ClutterConfig(num_objects=num_objects, asset_set=asset_set), skip_solved_scenes=True)
    env = AEReorientEnv(config, seed=seed)
    try:
        env.reset()
        brancher = Brancher(env.task, config, BranchingConfig(restore=restore), env.perceiver)
        point = brancher.save(planner_seed=env.decision_seed())
        outcomes = brancher.branch(point, valid_actions(point, actions, np.random.default_rng(seed)))
        swept = [o.action for o in outcomes if o.push.swept][:1] * repeat_first
        return [o.summary() for o in outcomes + brancher.branch(point, swept)]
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
