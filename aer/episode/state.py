"""What the TorchRL env remembers within one episode (:class:`EpisodeState`): the latest perception, the
outcomes of the last push and grasp, the counters the records report, and the wall time per stage."""

from __future__ import annotations

from dataclasses import dataclass, field

from aer.episode.perception import Perception
from aer.skills.grasp import GraspOutcome
from aer.skills.push import PushOutcome


@dataclass
class EpisodeState:
    """What the env remembers within an episode (plain Python: not part of the TensorDict)."""

    perception: Perception | None
    """None only while the episode's first observation is being made."""
    visibility: float
    start_visibility: float = 0.0
    last_push: PushOutcome | None = None
    last_grasp: GraspOutcome | None = None
    end_reason: str = ""
    pose_appearance: str = ""
    """How colour decided the target's up or down for the last grasp (``PoseEstimate.appearance``, or
    'resolved_after_lift' / 'resolved_by_turn' / 'ambiguous' when a second look decided it or did not,
    'corrected_after_lift' when the view after the lift replaced an estimate not in doubt; after a grasp-time estimate that
    failed, the in-cup estimate's verdict, or 'failed_in_cup'); '' without a pose estimate."""
    scenes_skipped: int = 0
    sim_time_s: float = 0.0
    planning_time_s: float = 0.0
    pushes: int = 0
    """Pushes executed (the arm swept the push segment), the ones the push budget counts."""
    push_failures: int = 0
    """Executed pushes whose lift or way back to observe had no plan."""
    unplannable_pushes: int = 0
    """Unplannable pushes: the planner found no plan before the arm moved (not executed, not in ``pushes``)."""
    ineffective_pushes: int = 0
    """Executed pushes that moved no object (by more than ``PushConfig.moved_threshold_m``)."""
    push_gains: list[float] = field(default_factory=list)
    """The target's visibility gain of each executed push, in order, fraction in [-1, 1]."""
    masked_pushes: list[tuple[int | None, tuple[float, float]]] = field(default_factory=list)
    """(direction, start xy in world metres) of the pushes that left the scene as it was, since the last push
    that changed it (:func:`aer.episode.env.masked_after`): they and their neighbours are out of the action
    mask, so that no policy tries them again from the same state. Direction None when the approach or descent
    had no plan (then no push may start there, whatever its direction)."""
    wall_s: dict[str, float] = field(default_factory=dict)
    """Wall time spent per stage so far in this episode, seconds: 'scene' (reset: rebuild, pile, target
    draw, first render), 'render' (top camera read-outs), 'visibility', 'perceive' (heightmaps, ROI, action
    mask), 'push' (planning + execution), 'grasp' (attempt, pose estimate, return to observe)."""
