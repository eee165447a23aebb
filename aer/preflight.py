"""The project's checks before any long work: the working directory, the renderer, then the assets (in
that order, all in seconds)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from aer_tasks.objects import DEFAULT_MODEL_IDS
from aer_tasks.system_checks import PreflightError, RendererReport, ensure_assets, ensure_renderer

REPO_ROOT = Path(__file__).resolve().parents[1]
"""The checkout this code runs from (the project installs editable): the folder the scripts' relative
default paths (``configs/``, ``results/``, ``runs/``, ``tasks/scenes/``) and the records' paths are
relative to."""


def require_repo_root(cwd: str | Path | None = None) -> None:
    """Stop the program (exit code 2) unless ``cwd`` (default: the current directory) is :data:`REPO_ROOT`.

    Every script calls this first, before parsing its flags, so a run from elsewhere is refused at once
    instead of failing later on a relative path (or writing its outputs in the wrong place)."""
    here = Path.cwd() if cwd is None else Path(cwd)
    if here.resolve() != REPO_ROOT:
        print(f"error: run the scripts from the repository root {REPO_ROOT} (cd {REPO_ROOT}); their default paths "
              f"(configs/, results/, runs/) are relative to it, and the current directory is {here}", file=sys.stderr)
        raise SystemExit(2)


def preflight(asset_set: str = "ycb", model_ids: tuple[str, ...] = DEFAULT_MODEL_IDS) -> RendererReport:
    """Stop the program with a message naming the fix if SAPIEN cannot render or the YCB set is missing."""
    try:
        report = ensure_renderer()
        if asset_set == "ycb":
            ensure_assets(model_ids)
    except PreflightError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    return report


def cpu_count() -> int:
    """CPU cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
