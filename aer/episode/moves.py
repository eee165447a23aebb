"""What the env and the brancher both do from a state, in one place: the look, the push of a decision, and
the pick (grasp, pose estimate, second look; the arm back at observe after a miss).

The env (``aer.episode.env``) runs them on the episode's state; the brancher (``aer.episode.branching``) on
a restored decision point. Both restore the simulation exactly first (``aer_tasks.physx_state``) and seed
the planner with the decision's seed (``aer.seeds.decision_seed``), so a push tried from a saved decision
point is the push the env executes there, and the pick after it is the env's pick, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aer.episode.config import EpisodeConfig
from aer.episode.perception import Perceiver, Perception
from aer.geometry import RoiWindow
from aer.skills.grasp import GraspOutcome, grasp
from aer.skills.motion import SuctionArm
from aer.skills.planner_seed import seed_planner_rng
from aer.skills.push import FreeMotion, PushOutcome, push_action
from aer.skills.second_look import estimate_in_cup, settle_estimate
from aer.vision.heightmap import CameraFrame
from aer.vision.pose_estimation import target_pose


@dataclass(frozen=True)
class View:
    """One top-camera look at the task: the frame, the target's segmentation id and what perception makes of it."""

    frame: CameraFrame
    target_id: int
    perception: Perception


def look(task, perceiver: Perceiver) -> View:
    """Render the top camera of ``task`` (the unwrapped ``AERClutter-v1``) and perceive it."""
    obs = task.get_obs(info={})  # the info (task.evaluate()) is not needed here
    return view_of(obs, perceiver)


def view_of(obs: dict, perceiver: Perceiver) -> View:
    """The :class:`View` of an observation the task returned (a reset's, or :func:`look`'s)."""
    frame = CameraFrame.from_observation(obs)
    target_id = int(obs["extra"]["target_seg_id"])
    return View(frame, target_id, perceiver.perceive(frame, target_id))


def push_at_decision(
    planner: SuctionArm, action: int, window: RoiWindow, *, episode: EpisodeConfig, obstacles: np.ndarray | None,
    planner_seed: int, free_motion: FreeMotion = "simulated",
) -> PushOutcome:
    """Push ``action`` (a flat index in the ROI ``window``) with the planner seeded for its decision
    (``planner_seed``), from the state the caller restored; ``obstacles``: (N, 3) world points of the view the
    decision was made on."""
    seed_planner_rng(planner_seed)
    return push_action(
        planner, action, window, config=episode.push, observe_qpos=planner.base_env.agent.keyframes["observe"].qpos,
        obstacles=obstacles, free_motion=free_motion,
    )


@dataclass(frozen=True)
class Pick:
    """A pick's outcome: the grasp (``tcp_in_object`` in the estimated object frame when the episode
    estimates poses), the estimate's verdict and the simulated time of the move back after a miss."""

    grasp: GraspOutcome
    pose_appearance: str
    """'' without an estimate, else its verdict (``aer.skills.second_look``: 'none', 'resolved_by_turn', ...)."""
    back_sim_time_s: float
    """Simulated seconds of the arm's move back to its observe pose after a missed grasp (0 when held)."""

    @property
    def sim_time_s(self) -> float:
        return self.grasp.sim_time_s + self.back_sim_time_s


def pick(
    planner: SuctionArm, view: View, *, episode: EpisodeConfig, planner_seed: int,
    prefer_grasp: Callable[[np.ndarray], bool] | None = None,
) -> Pick:
    """Grasp the target seen in ``view`` as ``episode`` says: with ``estimate_grasp_pose``, its pose is
    estimated first and an estimate in doubt settled after the lift (or estimated in the cup when the view
    gave none); a miss takes the arm back to its observe pose. ``planner_seed`` seeds the candidates' order
    where ``GraspConfig.ordering`` is 'random'; ``prefer_grasp`` (the place's goal check) ranks cup turns."""
    task = planner.base_env
    model_id, asset_set = task.model_ids[task.target_index], episode.task.asset_set
    estimate = None
    if episode.estimate_grasp_pose:
        estimate = target_pose(episode.pose_estimation, view.frame, view.target_id, model_id, asset_set)
        estimate = estimate if estimate.ok else None
    outcome = grasp(
        planner, frame=view.frame, target_id=view.target_id, target_index=task.target_index, config=episode.grasp,
        rng=np.random.default_rng(planner_seed), object_pose=None if estimate is None else estimate.matrix, prefer_grasp=prefer_grasp,
    )
    appearance = "" if estimate is None else estimate.appearance
    if outcome.ok and episode.estimate_grasp_pose and estimate is None:  # the in-cup view is the one left
        outcome, appearance = estimate_in_cup(planner, outcome, target_id=view.target_id, asset_set=asset_set,
                                              pose_config=episode.pose_estimation, config=episode.second_look)
    elif outcome.ok and estimate is not None:
        outcome, appearance = settle_estimate(planner, outcome, estimate, target_id=view.target_id, asset_set=asset_set,
                                              pose_config=episode.pose_estimation, config=episode.second_look)
    back_s = 0.0
    if not outcome.ok:
        back = planner.plan_to_qpos(qpos=task.agent.keyframes["observe"].qpos, avoid_obstacles=False)
        if back.ok:
            back_s = planner.execute(back).sim_time_s
    return Pick(outcome, appearance, back_s)
