"""Shared test set-up.

- Importing ``aer_tasks`` first points ``MS_ASSET_DIR`` at a YCB set it finds (before mani_skill is imported)
  and registers the task.
- Tests marked ``render`` need SAPIEN's Vulkan renderer: the renderer probe (``aer_tasks.system_checks``) runs
  once per session, before the first such test; if no driver works they are skipped with the probe's fix
  as the reason, instead of failing one by one.
- Tests marked ``busy`` run more busy processes than their one core (a Ray cluster, two episode workers);
  tests marked ``replays`` compare a planned episode with a record or with another run of it. RRT's budget
  is wall-clock (``aer.skills.motion.MotionConfig.rrt_time_s``), so a replay holds only where each of its
  processes has a core: under xdist a ``busy`` test holds a run-wide file lock exclusively and a ``replays``
  test shares it, so that the two never run side by side (measured: on CI, beside the other worker's tests,
  the behaviour check lost two push plans and recorded another episode).
- The slowest files run first (:data:`SLOWEST_FILES`), so that the two xdist workers (``--dist loadfile``) end
  together instead of one running a long file alone at the end, in an order that puts the ``busy`` files
  beside unmarked ones (the run's summary says how long marked tests waited for the lock).
"""

import contextlib
import fcntl
import functools
import tempfile
import time
from pathlib import Path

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
    "tests/test_jobs.py",  # seconds of one xdist worker in a full run on 2 cores (`make test` at ded807a): 255, busy
    "tests/skills/test_place.py",  # 211: beside the busy Ray tests
    "tests/learning/test_train.py",  # 405, replays
    "tests/vision/test_pose_estimation.py",  # 86
    "tests/tasks/test_clutter.py",  # 83
    "tests/skills/test_second_look.py",  # 71
    "tests/studies/test_push_ranking.py",  # 148, replays: beside test_train's
    "tests/evaluation/test_runner.py",  # 332, busy then replays
)
"""Test files that take the longest, in an order that keeps ``busy`` files beside unmarked ones (xdist gives files
0 and 2 to one worker, 1 and 3 to the other, then the next file to whichever runs low); the others follow in
collection order."""


def pytest_collection_modifyitems(config, items):
    """The files of :data:`SLOWEST_FILES` first, in that order; the sort is stable, so every other test keeps its place."""
    rank = {path: index for index, path in enumerate(SLOWEST_FILES)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))


def pytest_runtest_setup(item):
    if item.get_closest_marker("render") is not None and (problem := _renderer_problem()) is not None:
        pytest.skip(f"needs a Vulkan renderer: {problem}")


def _core_lock_mode(item) -> int | None:
    """fcntl lock mode a test holds on the run's core lock: exclusive if ``busy``, shared if ``replays``, else None."""
    if item.get_closest_marker("busy") is not None:
        return fcntl.LOCK_EX
    return fcntl.LOCK_SH if item.get_closest_marker("replays") is not None else None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Hold the run's core lock (see the module docstring) over the test's set-up, call and tear-down; only
    under xdist, where another worker runs beside it (one process has nothing to share its cores with)."""
    mode, worker = _core_lock_mode(item), getattr(item.config, "workerinput", None)
    with contextlib.ExitStack() as stack:
        if mode is not None and worker is not None:
            lock = stack.enter_context(open(Path(tempfile.gettempdir()) / f"aer-cores-{worker['testrunuid']}.lock", "a"))
            start = time.perf_counter()
            fcntl.flock(lock, mode)  # closing the file releases it, also if the test fails
            item.user_properties.append(("core_lock_wait_s", time.perf_counter() - start))
        yield


def pytest_terminal_summary(terminalreporter):
    """How long tests waited for the core lock, in all (the price of keeping replays beside no busy test)."""
    waits = [value for report in terminalreporter.stats.get("passed", []) + terminalreporter.stats.get("failed", [])
             if report.when == "call" for key, value in report.user_properties if key == "core_lock_wait_s"]
    if waits:
        terminalreporter.write_line(f"core lock: {len(waits)} busy or replays tests waited {sum(waits):.0f} s in all, the longest {max(waits):.0f} s")
