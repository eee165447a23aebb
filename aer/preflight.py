"""The project's check before any long work: renderer, then assets (in that order, both in seconds)."""

from __future__ import annotations

import sys

from aer_tasks.objects import DEFAULT_MODEL_IDS
from aer_tasks.preflight import PreflightError, RendererReport, ensure_assets, ensure_renderer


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
