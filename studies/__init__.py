"""One-off studies: each answered one question about the method, with its code, its entry point
(``python -m studies.<name>``), its report and a ``manifest.json`` of what it ran on (pile ranges, commits
compared). Studies import ``aer``; ``aer`` never imports a study (``tests/test_layout.py``)."""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def manifest(study: str) -> dict:
    """The parsed ``studies/<study>/manifest.json``: the study's inputs (piles, seeds, commits compared)."""
    return json.loads((HERE / study / "manifest.json").read_text())
