"""On-policy push data (DAgger): piles whose episode continues from a push FCN's own pick, so that each
decision point after the first is a state that policy reaches, labelled by the branching collector as any
other (``aer.pushdata.collect``; the same jobs, backends and records, with ``CollectConfig.model`` set).

At each decision point the random pushes come first (the default collection's first
``pushes_per_decision - 1`` draws without the pick), then the model's highest-Q valid push on the point's
own observation, which the episode continues from. Entry point: ``scripts/collect_pushes.py --model M``.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from aer.config import check
from aer.episode.branching import DecisionPoint
from aer.pushdata.collect import CollectConfig, collect, pile_job


def collect_on_policy(config: CollectConfig, command: str = "", progress: bool = True) -> Path:
    """:func:`aer.pushdata.collect.collect` of piles that continue from ``config.model``'s pick (checked first)."""
    check(config.model is not None and Path(config.model).is_file(), "model", f"{config.model} is not a file: give a model.pt")
    return collect(config, command, progress, module=__name__)


def model_pick(model: Path) -> Callable[[DecisionPoint], int]:
    """The highest-Q valid push of the FCN in ``model`` on a decision point's observation (its ROI's height
    map and target mask, and its action mask), as a flat action index."""
    from aer.learning.model_io import load_model
    from aer.learning.policies import learned_push

    net = load_model(model).eval()

    def pick(point: DecisionPoint) -> int:
        p = point.perception
        height = torch.from_numpy(np.ascontiguousarray(p.roi(p.maps.height)))[None]
        target = torch.from_numpy(np.ascontiguousarray(p.roi(p.target_mask)).astype(np.float32))[None]
        return learned_push(net, height, target, torch.from_numpy(p.action_mask.reshape(-1)))

    return pick


if __name__ == "__main__":
    pile_job(json.loads(sys.argv[1]), lambda config: model_pick(config.model))
