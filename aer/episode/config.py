"""The exploration episode's settings (:class:`EpisodeConfig`): the clutter task it runs on, the
perception, skills and pose estimate it uses, and its budgets and ending rules."""

from __future__ import annotations

from dataclasses import dataclass, field

from aer.config import check
from aer.episode.perception import PerceptionConfig
from aer.skills.grasp import GraspConfig
from aer.skills.motion import MotionConfig
from aer.skills.place_config import RegraspSettings, SecondLookConfig
from aer.skills.push import PushConfig
from aer.vision.pose_estimation import PoseEstimationConfig
from aer_tasks.clutter import ClutterConfig


@dataclass(frozen=True)
class EpisodeConfig:
    """One exploration episode: scene, perception, skills, reward and ending rules."""

    task: ClutterConfig = field(default_factory=ClutterConfig)
    """The clutter task (``gym.make(TASK_ID, config=task)``): pile size, asset set, target visibility band,
    camera, goal, suction model. Training draws targets in (0.01, 0.9) visibility: every scene then needs
    exploring, and none is built only to be skipped."""
    max_pushes: int = 10
    """Push budget per episode (the paper's 10)."""
    explore_below_visibility: float = 0.9
    """Scenes whose target is at least this visible are grasped first, and explored only if that fails."""
    done_visibility: float = 0.9
    """Above this visibility, a failed grasp ends the episode (exploring more cannot help)."""
    change_cells: int = 200
    """Cells changed beyond the height threshold needed for the change bonus (200 cells = 8 cm^2)."""
    skip_solved_scenes: bool = False
    """Replace scenes that need no exploration (or cannot have any: target out of sight) by the next seed
    (training) instead of ending at reset."""
    unplannable_radius_m: float = 0.02
    """A push that left the scene as it was (unplannable, or executed and moved nothing, or executed and
    failed) takes the pushes starting within this distance of its start out of the action mask (those of its
    direction; of every direction if its approach or descent had no plan), until a push changes the scene:
    a greedy policy would otherwise pick the same push again (0 turns this off)."""
    max_unplannable_pushes: int = 20
    """Unplannable pushes allowed per episode. An unplannable push is not executed and does not count
    against ``max_pushes``; once this many were unplannable the episode ends ('unplannable_budget_spent')."""
    estimate_grasp_pose: bool = False
    """Estimate the target's pose (``pose_estimation``) before each grasp, so a successful grasp is known in
    the object's frame (``GraspOutcome.tcp_in_object``, needed to place it; evaluation turns this on)."""
    pose_estimation: PoseEstimationConfig = field(default_factory=PoseEstimationConfig)
    """The grasp-time estimate of the target's pose (with ``estimate_grasp_pose``)."""
    second_look: SecondLookConfig = field(default_factory=SecondLookConfig)
    """After a grasp whose estimate is in doubt (rival fits, or twins colour could not tell apart): how the
    held target is shown to the camera again."""
    push: PushConfig = field(default_factory=PushConfig)
    """The push primitive's geometry and motion (length, heights, speeds); the action mask assumes the same."""
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    """Heightmaps, action mask and height change."""
    grasp: GraspConfig = field(default_factory=GraspConfig)
    """Grasp candidates and execution."""
    motion: MotionConfig = field(default_factory=MotionConfig)
    """Planning and execution."""

    @property
    def regrasp(self) -> RegraspSettings:
        """What the place's regrasp reuses of this episode: its grasp, pose estimate and second look."""
        return RegraspSettings(grasp=self.grasp, pose_estimation=self.pose_estimation, second_look=self.second_look)

    def __post_init__(self):
        check(self.max_pushes >= 1, "max_pushes", "must be at least 1")
        check(0 < self.explore_below_visibility <= 1 and 0 < self.done_visibility <= 1, "done_visibility", "must be in (0, 1]")
        check(self.change_cells >= 1, "change_cells", "must be at least 1")
        check(self.unplannable_radius_m >= 0, "unplannable_radius_m", f"must be >= 0 metres, got {self.unplannable_radius_m}")
        check(self.max_unplannable_pushes >= 1, "max_unplannable_pushes", f"must be at least 1, got {self.max_unplannable_pushes}")
