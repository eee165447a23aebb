"""Scene sets: the shipped challenging scenes and the generator that makes (more of) them.

The paper's protocol evaluates on piles whose target is less than 20 % visible at the start; the 6
shipped ones were made by ``python scripts/make_scenes.py`` (see its ``--help``).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

SCENES_DIR = Path(__file__).parent / "scenes"
CHALLENGING_DIR = SCENES_DIR / "challenging"


def challenging_scene_paths() -> list[Path]:
    """The shipped challenging scene files, sorted by name."""
    return sorted(CHALLENGING_DIR.glob("*.json"))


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
