"""Run directories: one folder per run, ``runs/<name>__<seed>__<YYYYmmdd-HHMMSS>/``.

Every script that writes outputs makes its folder here, so each run keeps its resolved config, its log
and its outputs (images, videos, checkpoints, metrics) together.
"""

from __future__ import annotations

import contextlib
import logging
import time
from pathlib import Path
from typing import Any

from aer.config import ConfigError, check, dump_config, load_config, to_dict

RUNS_ROOT = Path("runs")


def make_run_dir(name: str, seed: int, config: Any, root: str | Path = RUNS_ROOT) -> Path:
    """Create a fresh run folder, write ``config.yaml`` (the resolved config) and start ``log.txt``.

    Returns the folder. A clash within the same second gets a ``-2``, ``-3`` ... suffix.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{name}__{seed}__{stamp}"
    run_dir, n = base, 1
    while True:
        try:
            run_dir.mkdir(parents=True)
            break
        except FileExistsError:
            n += 1
            run_dir = base.with_name(f"{base.name}-{n}")
    dump_config(config, run_dir / "config.yaml")
    attach_log_file(run_dir)
    return run_dir


def open_run_dir(config: Any, resumable: tuple[str, ...], needs: str) -> Path:
    """A new run folder for ``config`` (a dataclass with ``name``, ``seed``, ``runs_root`` and ``resume``), or
    ``config.resume`` once it holds ``needs`` and its saved ``config.yaml`` agrees with ``config`` in every
    field but ``resumable`` (and ``resume``); its ``log.txt`` then receives the ``aer`` loggers' lines."""
    from dataclasses import replace

    if config.resume is None:
        return make_run_dir(config.name, config.seed, config, root=config.runs_root)
    run_dir = Path(config.resume)
    check((run_dir / needs).is_file(), "resume", f"{run_dir} has no {needs}: give a run folder this script wrote")
    saved = load_config(type(config), run_dir / "config.yaml")
    mine, theirs = to_dict(replace(config, resume=None)), to_dict(replace(saved, resume=None))
    differ = sorted(k for k in mine if mine[k] != theirs[k] and k not in resumable)
    check(not differ, "resume", f"the run in {run_dir} was made with other values of: {', '.join(differ)}; "
                                f"resume with its config.yaml (only {', '.join(resumable)} may change)")
    attach_log_file(run_dir)
    return run_dir


def attach_log_file(run_dir: Path) -> None:
    """Send the ``aer`` loggers' INFO lines to ``run_dir/log.txt`` (appended: a resumed run continues its
    folder's log)."""
    path = Path(run_dir) / "log.txt"
    logger = logging.getLogger("aer")
    logger.setLevel(logging.INFO)
    if any(isinstance(h, logging.FileHandler) and Path(h.baseFilename) == path.resolve() for h in logger.handlers):
        return  # already attached in this process
    handler = logging.FileHandler(path)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logger.addHandler(handler)


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; else ``platform.processor()``, else 'unknown'). Episodes
    replay bit for bit on one machine; on another CPU the physics' floating point can differ, and a
    falling or sliding object then ends elsewhere (occluded test piles 33 and 75: dropped in session 16's
    records, placed on this session's AMD EPYC at the same commit)."""
    import platform

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def code_version() -> str:
    """The git commit of the code that runs (``unknown`` outside a checkout); '+' marks uncommitted changes
    outside ``results/`` (what runs write: changes there say nothing of the code)."""
    import subprocess

    from aer.preflight import REPO_ROOT

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)results"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+" if dirty else "")


@contextlib.contextmanager
def sole_writer(output: Path):
    """Hold ``output``'s writer lock (``<output>.lock``, an exclusive ``flock``) for the ``with`` block, or
    raise :class:`ConfigError` naming the process that holds it: one driver per output file or dataset,
    so two runs started on the same output cannot both run every job and write each record twice. The
    kernel drops the lock when its process ends, however it ends: a killed driver leaves none held (the
    lock file stays, naming the last holder)."""
    import fcntl
    import json
    import os
    import socket
    import sys

    lock_path = Path(f"{output}.lock")
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with lock_path.open("a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.seek(0)
            holder = lock.read().strip() or "another process"
            raise ConfigError(f"{output} is being written by {holder}: wait for it to end (or stop it), or pass another output folder") from None
        lock.seek(0)
        lock.truncate()
        lock.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                               "command": " ".join(sys.argv)}))
        lock.flush()
        yield
