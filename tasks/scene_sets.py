"""Scene sets: the shipped scene folders under ``tasks/scenes`` and the generator that makes them.

The paper's protocol evaluates on piles whose target is less than 20 % visible at the start
(``challenging``: 6 scenes); the project adds 30 such scenes, an occluded split (target below 50 %
visible) and validation twins of both. Each set is a folder of scene files made by
``python scripts/make_scenes.py --scene-set NAME`` (the seeds and bands: ``aer.evaluation.scenes.SCENE_SETS``).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

SCENES_DIR = Path(__file__).parent / "scenes"


def challenging_scene_paths() -> list[Path]:
    """The shipped challenging scene files (the paper protocol's 6), sorted by name."""
    return scene_set_paths("challenging")


def shipped_scene_sets() -> list[str]:
    """Names of the shipped scene sets (the folders of ``tasks/scenes``), sorted."""
    return sorted(p.name for p in SCENES_DIR.iterdir() if p.is_dir() and any(p.glob("*.json")))


def scene_set_paths(name: str) -> list[Path]:
    """The scene files of the shipped set ``name``, sorted by name; ValueError naming the sets if none."""
    paths = sorted((SCENES_DIR / name).glob("*.json"))
    if not paths:
        raise ValueError(f"no shipped scene set {name!r}: the sets are {', '.join(shipped_scene_sets())} (scripts/make_scenes.py --scene-set NAME makes one)")
    return paths


def generate_scenes(
    env, count: int, first_seed: int, visibility_range: tuple[float, float], out_dir: Path, prefix: str
) -> Iterator[Path]:
    """Reset ``env`` (an ``AERClutter-v1``) on seeds ``first_seed, first_seed + 1, ...`` and save the
    first ``count`` piles whose target visibility lies in ``visibility_range``; yields each file written.

    The env's own ``target_visibility_range`` picks the target among the pile's objects; seeds whose
    pile has none in range are skipped.
    """
    from aer_tasks.clutter import SceneGenerationError
    from aer_tasks.scene_file import save_scene

    low, high = visibility_range
    seed, written = first_seed, 0
    while written < count:
        try:
            env.reset(seed=seed)
        except SceneGenerationError:
            seed += 1
            continue
        spec = env.unwrapped.current_scene()
        if low <= spec.target_visibility <= high:
            yield save_scene(spec, out_dir / f"{prefix}_{written:02d}_seed{seed}.json")
            written += 1
        seed += 1
