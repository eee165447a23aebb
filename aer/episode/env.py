"""The AE-Reorient exploration episode as a TorchRL environment: one step is one push, executed, or
unplannable (the planner found no plan for it).

This is the one place that adapts the ManiSkill task to TorchRL. The policy sees TensorDict keys only:

- ``height``: (1, 224, 224) float32, metres above the table, the ROI of the workspace heightmap;
- ``target_mask``: (1, 224, 224) float32, 1 where the top-most point is the target;
- ``action_mask``: (16 * 224 * 224,) bool, the valid pushes (``aer.episode.action_mask``), less those near
  the pushes that left the scene as it was: unplannable, moved nothing, or failed (:func:`masked_after`,
  ``EpisodeConfig.unplannable_radius_m``), so that no policy is stuck on one;
- ``visibility``: (1,) float32, the target's visibility in [0, 1].

The action is one flat index over 16 directions x ROI cells (``aer.geometry.encode_action``). The reward
is the paper's, defined in ``aer.episode.reward``: the visibility gain's term, the change bonus, and the
grasp bonus if the grasp tried after the push succeeds.

An unplannable push (no plan for its approach, descent or push segment; the arm never moves) is a step of
its own: reward 0, no grasp tried, not counted against the push budget, and the push leaves the action
mask (``EpisodeConfig.unplannable_radius_m``, ``max_unplannable_pushes``); the paper leaves such pushes open.

Episode ends (``terminated``): the grasp succeeds; visibility > 90 % and the grasp still fails; the
target is out of sight or off the table; no push is valid; the physics blew up (``physics_fault: ...``,
see ``ClutterEnv.physics_fault``: recorded as the end reason, never raised). ``truncated``: the push budget
(10) or the unplannable-push budget is spent.
When to explore (the paper's rule): a scene is explored only if the target is < 90 % visible or the
first grasp fails; with ``skip_solved_scenes`` (training) such scenes are replaced by the next seed.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import replace

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from aer import seeds
from aer.episode.action_mask import without_pushes_near
from aer.episode.config import EpisodeConfig
from aer.episode.moves import pick, push_at_decision, view_of
from aer.episode.perception import Perceiver, Perception
from aer.episode.reward import GRASP_BONUS, UNPLANNABLE_REWARD, push_reward
from aer.episode.state import EpisodeState
from aer.geometry import NUM_DIRECTIONS, ROI
from aer.skills.grasp import GraspOutcome
from aer.skills.motion import SuctionArm
from aer.skills.place import PlaceConfig, PlaceOutcome, place
from aer.skills.place_motions import goal_reachable
from aer.skills.push import PushOutcome
from aer.skills.settle import settle_table
from aer.vision.heightmap import obstacle_points
from aer_tasks.physx_state import restore_state

NUM_ACTIONS = NUM_DIRECTIONS * ROI * ROI


class AEReorientEnv(EnvBase):
    """TorchRL env over one CPU-sim ``AERClutter-v1`` (see the module docstring for keys and rules).

    Scenes come from successive seeds starting at ``seed`` (or ``set_seed``), or from ``scene_files``
    (cycled), so a collector can drive it without arguments. ``state`` holds the episode's bookkeeping
    (pushes, outcomes, times, end reason) for logs and evaluation records.
    """

    def __init__(self, config: EpisodeConfig | None = None, *, seed: int = 0, scene_files: list | None = None, render_mode=None,
                 place: PlaceConfig | None = None):
        super().__init__(device="cpu", batch_size=[], allow_done_after_reset=True)
        import gymnasium as gym

        from aer_tasks.envs import TASK_ID

        self.config = config = config if config is not None else EpisodeConfig()
        self.gym_env = gym.make(TASK_ID, config=config.task, render_mode=render_mode)
        self.task = self.gym_env.unwrapped
        _freeze_long_lived_objects()
        self.perceiver = Perceiver(config.perception, config.push)
        self.scene_files = list(scene_files or [])
        self._next_seed, self._next_scene = seed, 0
        self.state: EpisodeState | None = None
        self.last_finished: EpisodeState | None = None
        """The state of the episode that ended last (a collector resets the env right after the done step,
        so ``state`` already belongs to the next episode when the done transition reaches the caller)."""
        self._episode_done = True
        self._cursor_at_reset = self._cursor()
        self.on_robot_step = None
        """Called after every control step of the robot (e.g. an ``aer.evaluation.video.FrameRecorder``), or None."""
        self.on_pushed = None
        """Called after every executed push, once ``state`` holds the view after it (before the grasp
        attempt that follows), or None: a video shows the push's effect from there."""
        self.place_config = place
        """How a grasped target is placed (:meth:`place_held_target`), or None (training: the episode ends at
        the grasp). With it, every grasp tries first the cup turns from which a goal place has IK: a grasp the
        place cannot use is lost downstream."""
        self._make_specs()

    def _make_specs(self):
        image = (1, ROI, ROI)
        self.observation_spec = Composite(
            height=Unbounded(shape=image, dtype=torch.float32),
            target_mask=Unbounded(shape=image, dtype=torch.float32),
            action_mask=Binary(n=NUM_ACTIONS, shape=(NUM_ACTIONS,), dtype=torch.bool),
            visibility=Unbounded(shape=(1,), dtype=torch.float32),
        )
        self.action_spec = Categorical(n=NUM_ACTIONS, shape=(), dtype=torch.int64)
        self.reward_spec = Unbounded(shape=(1,), dtype=torch.float32)
        self.done_spec = Composite(
            done=Binary(n=1, shape=(1,), dtype=torch.bool),
            terminated=Binary(n=1, shape=(1,), dtype=torch.bool),
            truncated=Binary(n=1, shape=(1,), dtype=torch.bool),
        )

    # ------------------------------------------------------------- TorchRL interface
    def _set_seed(self, seed: int | None):
        if seed is not None:
            self._next_seed = int(seed)

    def scene_cursor(self) -> dict:
        """Where the next unfinished episode starts: its first scene seed (or scene file index). After an
        episode ended that is the next reset; during one (or just after a collector's automatic reset) it is
        that episode's own start. :meth:`set_scene_cursor` on a fresh env replays it."""
        return dict(self._cursor() if self._episode_done else self._cursor_at_reset)

    def set_scene_cursor(self, cursor: dict) -> None:
        self._next_seed, self._next_scene = cursor["next_seed"], cursor["next_scene"]

    def _cursor(self) -> dict:
        return {"next_seed": self._next_seed, "next_scene": self._next_scene}

    def _reset(self, tensordict: TensorDict | None = None, **kwargs) -> TensorDict:
        self._cursor_at_reset = self._cursor()
        skipped = 0
        while True:
            self._start_scene()
            state = self.state
            state.scenes_skipped = skipped
            unexplorable = _nothing_to_explore(state.perception)
            if unexplorable:
                if self.config.skip_solved_scenes:  # training takes the next scene
                    skipped += 1
                    continue
                return self._observation(done=True, reason=unexplorable)
            if state.visibility < self.config.explore_below_visibility:
                return self._observation()
            first = self._try_grasp()
            if not first.ok:  # the attempt may have moved things: look again before exploring
                state.perception, state.visibility = self._observe()
                unexplorable = _nothing_to_explore(state.perception)
                if unexplorable and self.config.skip_solved_scenes:  # e.g. the cup knocked the target out of sight
                    skipped += 1
                    continue
                return self._observation(done=bool(unexplorable), reason=unexplorable)
            if not self.config.skip_solved_scenes:
                return self._observation(done=True, reason="grasped_without_pushing")
            skipped += 1

    def _step(self, tensordict: TensorDict) -> TensorDict:
        state = self.state
        action = int(tensordict["action"])
        if state.perception.action_mask is None or not state.perception.action_mask.reshape(-1)[action]:
            raise ValueError(f"action {action} is not a valid push in this state (see the 'action_mask' key)")
        before = state.perception
        self._push(action)
        if not state.last_push.swept:
            return self._unplannable_step()
        after = self._observe()
        dv = after[1] - state.visibility
        changed = self.perceiver.height_change(before, after[0]) >= self.config.change_cells
        state.perception, state.visibility = after
        state.pushes += 1
        state.push_gains.append(dv)
        if self.on_pushed is not None:
            self.on_pushed()
        reward = push_reward(dv, changed)
        terminated, reason = self._ending_after_push()
        if not terminated:
            outcome = self._try_grasp()
            if outcome.ok:
                reward += GRASP_BONUS
                terminated, reason = True, "grasped"
            else:
                state.perception, state.visibility = self._observe()
                terminated, reason = self._ending_after_grasp()
        truncated = not terminated and state.pushes >= self.config.max_pushes
        if truncated:
            reason = "push_budget_spent"
        state.end_reason = reason if (terminated or truncated) else ""
        out = self._observation(done=terminated or truncated, reason=state.end_reason, truncated=truncated)
        out["reward"] = torch.tensor([reward], dtype=torch.float32)
        return out

    def _unplannable_step(self) -> TensorDict:
        """The step of an unplannable push: the arm never moved, so the scene and view are as they were,
        less the push and its neighbours in the action mask. It earns ``UNPLANNABLE_REWARD``, does not count
        against the push budget and tries no grasp (nothing changed); the episode ends once
        ``max_unplannable_pushes`` were unplannable, or when no valid push is left."""
        state = self.state
        state.unplannable_pushes += 1
        state.perception = self._without_masked(state.perception)
        truncated = state.unplannable_pushes >= self.config.max_unplannable_pushes
        terminated = not truncated and not state.perception.any_valid_push
        state.end_reason = "unplannable_budget_spent" if truncated else ("no_valid_push" if terminated else "")
        out = self._observation(done=terminated or truncated, reason=state.end_reason, truncated=truncated)
        out["reward"] = torch.tensor([UNPLANNABLE_REWARD], dtype=torch.float32)
        return out

    # ------------------------------------------------------------- episode pieces
    def _start_scene(self):
        start = time.perf_counter()
        if self.scene_files:
            planner_seed = self._next_scene
            obs, _ = self.gym_env.reset(options={"scene": str(self.scene_files[self._next_scene % len(self.scene_files)])})
            self._next_scene += 1
        else:
            planner_seed = self._next_seed
            obs, _ = self.gym_env.reset(seed=self._next_seed)
            self._next_seed += 1
        self.planner = SuctionArm(self.gym_env, self.config.motion, seed=planner_seed)
        self._pile_seed = planner_seed
        self._push_seed = seeds.decision_seed(planner_seed, 0)
        self.planner.on_step = self.on_robot_step
        self.state = EpisodeState(perception=None, visibility=0.0)
        self.state.wall_s["scene"] = time.perf_counter() - start
        self.state.perception, self.state.visibility = self._perceive(obs)
        self.state.start_visibility = self.state.visibility

    def _observe(self) -> tuple[Perception, float]:
        with self._timed("render"):
            obs = self.task.get_obs(info={})  # the info (task.evaluate()) is not needed here
        return self._perceive(obs)

    def _perceive(self, obs: dict) -> tuple[Perception, float]:
        with self._timed("perceive"):
            self._view = view_of(obs, self.perceiver)
            perception = self._without_masked(self._view.perception)
        with self._timed("visibility"):
            visibility = float(self.task.target_visibility().visibility)
        return perception, visibility

    @contextmanager
    def _timed(self, stage: str):
        """Add the wall time of the ``with`` body to ``state.wall_s[stage]``."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.state.wall_s[stage] = self.state.wall_s.get(stage, 0.0) + time.perf_counter() - start

    def decision_seed(self) -> int:
        """The planner seed of the coming push (``aer.seeds.decision_seed`` of this pile and the pushes tried)."""
        return seeds.decision_seed(self._pile_seed, self.state.pushes + self.state.unplannable_pushes)

    def _push(self, action: int) -> None:
        """Execute push ``action`` from an exact restore of the current state and a planner seeded for this
        decision (``aer_tasks.physx_state``, ``decision_seed``): what follows depends on the state dict and the
        action alone, so a push tried from a saved decision point (``aer.episode.branching``) is this one."""
        state = self.state
        restore_state(self.task, self.task.get_state_dict())
        self._push_seed = self.decision_seed()
        with self._timed("push"):
            outcome = push_at_decision(
                self.planner, action, state.perception.window, episode=self.config, planner_seed=self._push_seed,
                obstacles=obstacle_points(self._view.frame, self.task.robot_seg_ids),
            )
        state.last_push = outcome
        state.push_failures += outcome.swept and outcome.status != "ok"
        state.ineffective_pushes += outcome.swept and not outcome.moved
        state.masked_pushes = masked_after(state.masked_pushes, outcome)
        state.sim_time_s += outcome.sim_time_s
        state.planning_time_s += outcome.planning_time_s

    def _without_masked(self, perception: Perception) -> Perception:
        """``perception`` with the pushes near those that left the scene as it was (``state.masked_pushes``) masked out."""
        if not self.state.masked_pushes or not perception.target_seen or self.config.unplannable_radius_m == 0:
            return perception
        mask = without_pushes_near(perception.action_mask, perception.window, self.state.masked_pushes, self.config.unplannable_radius_m)
        return replace(perception, action_mask=mask)

    def grasp_now(self) -> GraspOutcome:
        """Try to grasp the target from the current view (the no-push baseline's only action)."""
        return self._try_grasp()

    def _try_grasp(self) -> GraspOutcome:
        """The pick from the current view (``aer.episode.moves.pick``), seeded as the decision whose push
        led here (the pile's first decision before any push), as a branch from that decision point picks."""
        state = self.state
        with self._timed("grasp"):
            prefer = None if self.place_config is None else self._place_reachable
            picked = pick(self.planner, self._view, episode=self.config, planner_seed=self._push_seed, prefer_grasp=prefer)
        state.pose_appearance, state.last_grasp = picked.pose_appearance, picked.grasp
        state.sim_time_s += picked.sim_time_s
        state.planning_time_s += picked.grasp.planning_time_s
        return picked.grasp

    def _place_reachable(self, grasp_in_object: np.ndarray) -> bool:
        """Whether the place has a goal pose with IK for the (4, 4) TCP pose ``grasp_in_object`` (object frame)."""
        return goal_reachable(self.planner, grasp_in_object, self.place_config)

    def place_held_target(self, intermediate_release: bool = True) -> PlaceOutcome | None:
        """Reorient and place the target if the last grasp holds it with a known grasp pose (else None), as
        ``place_config`` says; the regrasp after an intermediate release (allowed with ``intermediate_release``:
        it needs the class's settle table, built once and cached) picks as this episode does."""
        grasp = self.state.last_grasp
        if self.place_config is None or not (self.task.target_held() and grasp is not None and grasp.tcp_in_object is not None):
            return None
        model_id = self.task.model_ids[self.task.target_index]
        settle = settle_table(model_id, self.config.task.asset_set, self.place_config.intermediate_clearance_m) if intermediate_release else None
        return place(self.planner, config=self.place_config, tcp_in_object=grasp.tcp_in_object, settle=settle, regrasp=self.config.regrasp)

    def _ending_after_push(self) -> tuple[bool, str]:
        state = self.state
        fault = self.task.physics_fault()
        if fault:
            return True, fault
        if not bool(self.task.evaluate()["fail"]) and state.perception.target_seen:
            return False, ""
        return True, "target_out_of_sight"

    def _ending_after_grasp(self) -> tuple[bool, str]:
        state = self.state
        if not state.perception.target_seen:
            return True, "target_out_of_sight"
        if state.visibility > self.config.done_visibility:
            return True, "visible_but_grasp_failed"
        if not state.perception.any_valid_push:
            return True, "no_valid_push"
        return False, ""

    def observation(self) -> TensorDict:
        """The current observation: ``height``, ``target_mask``, ``action_mask``, ``visibility`` (as in the
        module docstring; zeros when the target is out of sight). Changes nothing (e.g. for Q-map images)."""
        state = self.state
        perception = state.perception
        if perception.target_seen:
            height = perception.roi(perception.maps.height)
            target = perception.roi(perception.target_mask).astype(np.float32)
            mask = perception.action_mask.reshape(-1)
        else:
            height = np.zeros((ROI, ROI), np.float32)
            target = np.zeros((ROI, ROI), np.float32)
            mask = np.zeros(NUM_ACTIONS, bool)
        return TensorDict(
            {
                "height": torch.from_numpy(np.ascontiguousarray(height))[None],
                "target_mask": torch.from_numpy(np.ascontiguousarray(target))[None],
                "action_mask": torch.from_numpy(np.ascontiguousarray(mask)),
                "visibility": torch.tensor([state.visibility], dtype=torch.float32),
            },
            batch_size=[],
        )

    def _observation(self, done: bool = False, reason: str = "", truncated: bool = False) -> TensorDict:
        """The observation with the done flags; records the end reason and keeps the spec's mask current."""
        if done and not truncated:
            self.state.end_reason = reason
        if done:
            self.last_finished = self.state
        self._episode_done = done
        out = self.observation()
        if out["action_mask"].any():  # random actions from the spec (e.g. env.rand_action) stay valid
            self.action_spec.update_mask(out["action_mask"].clone())
        out["done"] = torch.tensor([done])
        out["terminated"] = torch.tensor([done and not truncated])
        out["truncated"] = torch.tensor([truncated])
        return out

    def close(self, *, raise_if_closed: bool = True):
        self.gym_env.close()
        super().close(raise_if_closed=raise_if_closed)


def masked_after(masked: list[tuple[int | None, tuple[float, float]]], outcome: PushOutcome) -> list[tuple[int | None, tuple[float, float]]]:
    """The pushes to keep out of the action mask after ``outcome`` (``EpisodeState.masked_pushes``): none once a
    push executed and moved an object (the scene changed); else those before plus this one, which left the
    scene as it was (unplannable, moved nothing, or failed: a policy stuck on it pushed 10 times, 8 failed).
    Only a failed approach or descent masks every direction at its start (the same for every direction)."""
    if outcome.swept and outcome.status == "ok" and outcome.moved:
        return []
    every_direction = outcome.status in ("no_plan_approach", "no_plan_descend")
    return [*masked, (None if every_direction else outcome.direction, outcome.start_xy)]


def _nothing_to_explore(perception: Perception) -> str:
    """Why no push can be explored in ``perception`` ('target_out_of_sight', 'no_valid_push'), or ''."""
    if not perception.target_seen:
        return "target_out_of_sight"
    return "" if perception.any_valid_push else "no_valid_push"


def _freeze_long_lived_objects() -> None:
    """Move every object alive now (torch, the modules, the first scene) out of the garbage collector's
    reach. ManiSkill runs a full ``gc.collect()`` at each scene rebuild, i.e. at every reset here; with
    the long-lived objects frozen it scans only what episodes created: ~0.3 s -> ~0 s per reset."""
    import gc

    gc.collect()
    gc.freeze()

