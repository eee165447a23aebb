"""The demo: check the machine, then run one whole episode of a method (by default the trained push FCN in
``results/learned/model.pt``) on one scene: push until the target is exposed, grasp, reorient, place.
Writes the video (overview camera | top view with each chosen push, then the view after it), six frames of
it, the push strip, and the episode's record, exactly as the evaluation would record it
(``aer.evaluation.runner.run_episode``).
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from aer.config import check
from aer.episode.config import EpisodeConfig
from aer.preflight import preflight
from aer.rundir import make_run_dir
from aer.skills.place import PlaceConfig

log = logging.getLogger("aer.evaluation.demo")

DEMO_SCENE = Path("tasks/scenes/occluded_val/occluded_val_08_seed310008.json")


@dataclass(frozen=True)
class DemoConfig:
    """What the demo runs and where it writes."""

    method: str = "learned"
    """'learned' (the FCN in ``model``), 'heuristic', 'random' or 'none' (see ``aer.evaluation.runner``)."""
    model: Path = Path("results/learned/model.pt")
    """The trained FCN for ``method: learned``."""
    scene_file: Path = DEMO_SCENE
    """The scene file the demo runs (e.g. ``tasks/scenes/challenging/*.json``) unless ``seed`` is given. The
    default is a validation pile, not a test one, chosen by its start alone, not by how any method does on
    it: the first of ``tasks/scenes/occluded_val`` whose target starts below 10 % visible (the power drill,
    8.5 %; ``results/demo/README.md``)."""
    seed: int | None = None
    """Seed of a random pile to run instead of ``scene_file`` (e.g. ``--seed 3``)."""
    episode: EpisodeConfig = field(default_factory=lambda: EpisodeConfig(estimate_grasp_pose=True))
    """The episode, as the evaluation runs it (``aer.evaluation.runner.EvalConfig.episode``): e.g.
    ``episode.task.asset_set`` 'ycb' (meshes from the YCB set) or 'proxy' (boxes and cylinders, no files
    needed), ``episode.task.num_objects``, ``episode.max_pushes``."""
    place: PlaceConfig = field(default_factory=PlaceConfig)
    """Reorientation and place of the grasped target."""
    video_every: int = 5
    """Render a video frame every this many control steps (20 per simulated second)."""
    runs_root: Path = Path("runs")
    """Where the run folder is created."""

    def __post_init__(self):
        check(self.video_every >= 1, "video_every", "must be at least 1")
        if self.seed is None:
            check(Path(self.scene_file).is_file(), "scene_file", f"no file {self.scene_file}: give a scene file (scripts/make_scenes.py writes them)")

    def evaluation(self, out_dir: Path):
        """The same episode as an ``aer.evaluation.runner.EvalConfig`` (filmed) and its episode spec."""
        from aer.evaluation.runner import EvalConfig

        config = EvalConfig(
            method=self.method, model=self.model, scenes=self.scenes, episodes=1, first_seed=self.seed or 0, episode=self.episode,
            place=self.place, out_dir=out_dir, video_episodes=(0,), video_every=self.video_every,
        )
        return config, self.spec

    @property
    def scenes(self) -> str:
        """What the evaluation's ``scenes`` takes: 'random' for a seed, else the scene file's folder."""
        return "random" if self.seed is not None else str(Path(self.scene_file).resolve().parent)

    @property
    def spec(self) -> dict:
        """The demo's one episode, as ``aer.evaluation.runner.episode_specs`` gives episodes."""
        return {"episode": 0, "seed": self.seed} if self.seed is not None else {"episode": 0, "scene_file": str(self.scene_file)}


def run_demo(config: DemoConfig) -> Path:
    """Run the demo; returns the run folder (``episode.mp4``, ``frames.png``, ``summary.json``, and
    ``pushes.png``, the top view before each push with the push drawn and after the last, when it pushed).

    Raises :class:`ConfigError` before any work (and before the run folder exists) when the scene file or
    the model does not load."""
    preflight(asset_set=config.episode.task.asset_set)
    from aer.evaluation.errors import check_inputs
    from aer.evaluation.runner import run_episode
    from aer.evaluation.video import frame_strip
    from aer_tasks.scene_file import load_scene

    check_inputs([config.spec], config.scenes, config.model if config.method == "learned" else None)
    pile_seed = config.seed if config.seed is not None else load_scene(config.scene_file).seed or 0  # names the run folder
    run_dir = make_run_dir("demo", pile_seed, config, root=config.runs_root)
    evaluation, spec = config.evaluation(run_dir)  # checks the method and the model file's presence
    start = time.perf_counter()
    record = run_episode(evaluation, spec)
    video = run_dir / "episode.mp4"
    shutil.move(evaluation.video_path(0), video)
    if evaluation.strip_path(0).exists():
        shutil.move(evaluation.strip_path(0), run_dir / "pushes.png")
    shutil.rmtree(run_dir / "videos", ignore_errors=True)
    frame_strip(video, run_dir / "frames.png")
    summary = {**record, "wall_time_s": round(time.perf_counter() - start, 2)}
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    log.info("demo summary: %s", summary)
    return run_dir
