"""Shared test set-up.

- Importing ``aer_tasks`` first points ``MS_ASSET_DIR`` at a YCB set it finds (before mani_skill is imported)
  and registers the task.
- Tests marked ``render`` need SAPIEN's Vulkan renderer: the renderer probe (``aer_tasks.system_checks``) runs
  once per session, before the first such test; if no driver works they are skipped with the probe's fix
  as the reason, instead of failing one by one.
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


def pytest_runtest_setup(item):
    if item.get_closest_marker("render") is not None and (problem := _renderer_problem()) is not None:
        pytest.skip(f"needs a Vulkan renderer: {problem}")
