"""What goes wrong in an evaluation, said early and plainly.

- :func:`check_inputs`: the inputs every episode needs (each scene file, the model) are loaded once in the
  parent before the first episode, so a broken one stops the run at once, naming the file, instead of
  killing every episode's worker after its start-up (about 25 s each), and an empty scene folder is
  refused instead of writing an empty record file.

(Why an episode's worker process died is :func:`aer.jobs.worker_cause`'s.)
"""

from __future__ import annotations

from pathlib import Path

from aer.config import ConfigError
from aer.learning.model_io import load_model
from aer_tasks.scene_file import SceneFileError, load_scene


def check_inputs(specs: list[dict], scenes: str, model: Path | None) -> None:
    """Load every scene file of ``specs`` (``aer.evaluation.runner.episode_specs``) and ``model`` (None:
    the method needs none); raise :class:`ConfigError` naming the first file that fails and why, or the
    scene folder ``scenes`` if it holds no scene file."""
    if not specs:
        raise ConfigError(f"scene folder {scenes} holds no scene file (*.json): make some with scripts/make_scenes.py")
    for spec in specs:
        if "scene_file" in spec:
            try:
                load_scene(spec["scene_file"])
            except SceneFileError as err:
                raise ConfigError(f"{err} (no episode was run: fix or remove the file)") from None
    if model is not None:
        check_model(model)


def check_model(path: Path) -> None:
    """Load the model file ``path``; raise :class:`ConfigError` naming it when it cannot be read."""
    try:
        load_model(path)
    except ConfigError:
        raise
    except Exception as err:  # torch.load raises whatever its unpickler meets in a corrupt file
        raise ConfigError(f"model file {path} cannot be loaded ({type(err).__name__}: {err}): give a model.pt written by "
                          "scripts/train.py (no episode was run)") from None
