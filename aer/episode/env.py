"""The AE-Reorient exploration episode as a TorchRL environment: one step is one push, executed, or
unplannable (the planner found no plan for it).

This is the one place that adapts the ManiSkill task to TorchRL. The policy sees TensorDict keys only:

- ``height``: (1, 224, 224) float32, metres above the table, the ROI of the workspace heightmap;
- ``target_mask``: (1, 224, 224) float32, 1 where the top-most point is the target;
- ``action_mask``: (16 * 224 * 224,) bool, the valid pushes (``aer.episode.action_mask``), less those near
  the unplannable ones (see ``EpisodeConfig.unplannable_radius_m``);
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
from aer.episode.perception import Perceiver, Perception
from aer.episode.reward import GRASP_BONUS, UNPLANNABLE_REWARD, push_reward
from aer.episode.state import EpisodeState
from aer.geometry import NUM_DIRECTIONS, ROI
from aer.skills.grasp import GraspOutcome, grasp
from aer.skills.motion import SuctionMotionPlanner
from aer.skills.planner_seed import seed_planner_rng
from aer.skills.push import push_action
from aer.skills.second_look import estimate_in_cup, settle_estimate
from aer.vision.heightmap import CameraFrame, obstacle_points
from aer.vision.pose_estimation import target_pose
from aer_tasks.physx_state import restore_state

NUM_ACTIONS = NUM_DIRECTIONS * ROI * ROI


class AEReorientEnv(EnvBase):
    """TorchRL env over one CPU-sim ``AERClutter-v1`` (see the module docstring for keys and rules).

    Scenes come from successive seeds starting at ``seed`` (or ``set_seed``), or from ``scene_files``
    (cycled), so a collector can drive it without arguments. ``state`` holds the episode's bookkeeping
    (pushes, outcomes, times, end reason) for logs and evaluation records.
    """

    def __init__(self, config: EpisodeConfig | None = None, *, seed: int = 0, scene_files: list | None = None, render_mode=None):
        super().__init__(device="cpu", batch_size=[], allow_done_after_reset=True)
        import gymnasium as gym

        from aer_tasks.envs import TASK_ID

        self.config = config = config if config is not None else EpisodeConfig()
        self.gym_env = gym.make(TASK_ID, config=config.task, render_mode=render_mode)
        self.task = self.gym_env.unwrapped
        _freeze_long_lived_objects()
        self.perceiver = Perceiver(config.perception)
        self.scene_files = list(scene_files or [])
        self._next_seed, self._next_scene = seed, 0
        self._rng = np.random.default_rng(seed)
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
        self.grasp_preference = None
        """Whether what follows a grasp can use it, given the (4, 4) TCP pose in the estimated object frame
        (``grasp(prefer_grasp=...)``: each candidate's cup turns it accepts are tried first), or None. The
        evaluation sets the place's goal check: a grasp from which no goal place has IK is lost downstream."""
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
            self._rng = np.random.default_rng(seed)

    def scene_cursor(self) -> dict:
        """Where the next unfinished episode starts: its first scene seed (or scene file index) and the env's
        RNG state. After an episode ended that is the next reset; during one (or just after a collector's
        automatic reset) it is that episode's own start. :meth:`set_scene_cursor` on a fresh env replays it."""
        return dict(self._cursor() if self._episode_done else self._cursor_at_reset)

    def set_scene_cursor(self, cursor: dict) -> None:
        self._next_seed, self._next_scene = cursor["next_seed"], cursor["next_scene"]
        self._rng.bit_generator.state = cursor["rng"]

    def _cursor(self) -> dict:
        return {"next_seed": self._next_seed, "next_scene": self._next_scene, "rng": self._rng.bit_generator.state}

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
        state.perception = self._without_unplannable(state.perception)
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
        self.planner = SuctionMotionPlanner(self.gym_env, self.config.motion, seed=planner_seed)
        self._pile_seed = planner_seed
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
        self._frame = CameraFrame.from_observation(obs)
        self._target_id = int(obs["extra"]["target_seg_id"])
        with self._timed("perceive"):
            perception = self._without_unplannable(self.perceiver.perceive(self._frame, self._target_id))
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
        seed_planner_rng(self.decision_seed())
        with self._timed("push"):
            outcome = push_action(
                self.planner, action, state.perception.window, config=self.config.perception.action_mask.push,
                observe_qpos=self.task.agent.keyframes["observe"].qpos, obstacles=obstacle_points(self._frame, self.task.robot_seg_ids),
            )
        state.last_push = outcome
        state.push_failures += outcome.swept and outcome.status != "ok"
        if outcome.swept:
            state.unplannable.clear()
        else:  # the approach and descent are the same for every direction: only the push segment's failure is direction's own
            state.unplannable.append((outcome.direction if outcome.status == "no_plan_push" else None, outcome.start_xy))
        state.sim_time_s += outcome.sim_time_s
        state.planning_time_s += outcome.planning_time_s

    def _without_unplannable(self, perception: Perception) -> Perception:
        """``perception`` with the pushes near the unplannable ones (``state.unplannable``) masked out."""
        if not self.state.unplannable or not perception.target_seen or self.config.unplannable_radius_m == 0:
            return perception
        mask = without_pushes_near(perception.action_mask, perception.window, self.state.unplannable, self.config.unplannable_radius_m)
        return replace(perception, action_mask=mask)

    def grasp_now(self) -> GraspOutcome:
        """Try to grasp the target from the current view (the no-push baseline's only action)."""
        return self._try_grasp()

    def _try_grasp(self) -> GraspOutcome:
        with self._timed("grasp"):
            return self._grasp_or_back()

    def _grasp_or_back(self) -> GraspOutcome:
        state = self.state
        estimate = None
        if self.config.estimate_grasp_pose:
            estimate = target_pose(self.config.pose_estimation, self._frame, self._target_id, self.task.model_ids[self.task.target_index], self.config.task.asset_set)
            estimate = estimate if estimate.ok else None
        outcome = grasp(
            self.planner, frame=self._frame, target_id=self._target_id, target_index=self.task.target_index,
            config=self.config.grasp, rng=self._rng, object_pose=None if estimate is None else estimate.matrix,
            prefer_grasp=self.grasp_preference,
        )
        state.pose_appearance = "" if estimate is None else estimate.appearance
        if outcome.ok and self.config.estimate_grasp_pose and estimate is None:  # the in-cup view is the one left
            outcome, state.pose_appearance = estimate_in_cup(
                self.planner, outcome, target_id=self._target_id, asset_set=self.config.task.asset_set,
                pose_config=self.config.pose_estimation, config=self.config.second_look,
            )
        elif outcome.ok and estimate is not None:
            outcome, state.pose_appearance = settle_estimate(
                self.planner, outcome, estimate, target_id=self._target_id, asset_set=self.config.task.asset_set,
                pose_config=self.config.pose_estimation, config=self.config.second_look,
            )
        if not outcome.ok:
            self._back_to_observe()
        state.last_grasp = outcome
        state.sim_time_s += outcome.sim_time_s
        state.planning_time_s += outcome.planning_time_s
        return outcome

    def _back_to_observe(self) -> None:
        plan = self.planner.plan_to_qpos(qpos=self.task.agent.keyframes["observe"].qpos, avoid_obstacles=False)
        if plan.ok:
            self.state.sim_time_s += self.planner.execute(plan).sim_time_s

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

