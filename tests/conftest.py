"""Shared test set-up.

- Importing ``aer_tasks`` first points ``MS_ASSET_DIR`` at a YCB set it finds (before mani_skill is imported)
  and registers the task.
- Tests marked ``render`` need SAPIEN's Vulkan renderer: the renderer probe (``aer_tasks.system_checks``) runs
  once per session, before the first such test; if no driver works they are skipped with the probe's fix
  as the reason, instead of failing one by one.
- The slowest files run first (:data:`SLOWEST_FILES`), so that the two xdist workers (``--dist loadfile``) end
  together instead of one running a long file alone at the end.
"""

import functools

import pytest

import aer_tasks.envs  # noqa: F401


@functools.cache
def _renderer_problem() -> str | None:
    """None when SAPIEN can render (the probe may point VK_ICD_FILENAMES at lavapipe), else the reason."""
    from aer_tasks.system_checks import PreflightError, ensure_renderer

    try:
        ensure_renderer()
    except PreflightError as err:
        return str(err)
    return None


SLOWEST_FILES = (
    "tests/learning/test_train.py",  # seconds of one xdist worker in a full run on 2 cores (`make test` at ded807a): 405
    "tests/evaluation/test_runner.py",  # 332
    "tests/test_jobs.py",  # 255
    "tests/skills/test_place.py",  # 211
    "tests/studies/test_push_ranking.py",  # 148
    "tests/vision/test_pose_estimation.py",  # 86
    "tests/tasks/test_clutter.py",  # 83
    "tests/skills/test_second_look.py",  # 71
)
"""Test files that take the longest, longest first; the others follow in collection order."""


def pytest_collection_modifyitems(config, items):
    """The files of :data:`SLOWEST_FILES` first, in that order; the sort is stable, so every other test keeps its place."""
    rank = {path: index for index, path in enumerate(SLOWEST_FILES)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))


def pytest_runtest_setup(item):
    if item.get_closest_marker("render") is not None and (problem := _renderer_problem()) is not None:
        pytest.skip(f"needs a Vulkan renderer: {problem}")
