"""Is the visibility-to-grasp-success curve (``aer.pushdata.labels.GraspCurve``) calibrated on grasp
attempts it was not fitted to? Fit on the piles with even seeds, score on the piles with odd seeds: the
held-out log loss and Brier score against the constant rate (the fit's base rate, no visibility), and the
predicted against the observed success rate per visibility bin. Written to ``studies/grasp_curve/report.md``
by ``python -m studies.grasp_curve``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aer.evaluation.stats import wilson_interval
from aer.pushdata.dataset import PushDataset
from aer.pushdata.labels import GraspCurve, grasp_attempts


def split_attempts(dataset: PushDataset) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{'fit': ..., 'held_out': ...}: (K,) visibility after the push and (K,) bool held, by pile seed parity."""
    parts = {"fit": [], "held_out": []}
    for seed, record in dataset.piles.items():
        parts["fit" if seed % 2 == 0 else "held_out"].append(grasp_attempts(record))
    return {k: (np.concatenate([v for v, _ in p]), np.concatenate([s for _, s in p])) for k, p in parts.items()}


def calibration(dataset: PushDataset, bins: int = 5) -> dict:
    """The held-out scores of the curve fitted on the other half, and per-bin rates (equal-count bins)."""
    split = split_attempts(dataset)
    curve = GraspCurve.fit(*split["fit"])
    base = float(split["fit"][1].mean())
    visibility, held = split["held_out"]
    p, q = np.clip(curve(visibility), 1e-6, 1 - 1e-6), np.full(len(held), base)
    loss = lambda prob: float(-np.mean(held * np.log(prob) + (~held) * np.log(1 - prob)))  # noqa: E731
    edges = np.quantile(visibility, np.linspace(0, 1, bins + 1))
    index = np.clip(np.searchsorted(edges, visibility, side="right") - 1, 0, bins - 1)
    rows = [{"range": (float(edges[b]), float(edges[b + 1])), "predicted": float(p[index == b].mean()),
             "observed": wilson_interval(int(held[index == b].sum()), int((index == b).sum()))} for b in range(bins)]
    return {"curve": curve, "base_rate": base, "held_out": len(held), "log_loss": (loss(p), loss(q)),
            "brier": (float(np.mean((p - held) ** 2)), float(np.mean((q - held) ** 2))), "bins": rows}


def write_calibration(dataset: PushDataset, path: Path, command: str) -> str:
    c = calibration(dataset)
    curve = c["curve"]
    lines = [
        "# The grasp curve on held-out grasp attempts", "",
        f"Made by `{command}` from `{', '.join(map(str, dataset.folders))}` ({len(dataset.piles)} piles). Fitted on the attempts of even-seed piles "
        f"({curve.attempts}: intercept {curve.intercept:.2f}, slope {curve.slope:.2f}), scored on those of odd-seed piles ({c['held_out']}).", "",
        "| held-out score | curve | constant rate |", "|---|---:|---:|",
        f"| log loss | {c['log_loss'][0]:.4f} | {c['log_loss'][1]:.4f} |",
        f"| Brier score | {c['brier'][0]:.4f} | {c['brier'][1]:.4f} |", "",
        f"The constant rate is the fitted half's success rate, {c['base_rate']:.3f}: a curve that scores no better knows nothing "
        "of visibility beyond it.", "",
        "| visibility after the push | attempts | predicted P(held) | observed (Wilson 95 %) |", "|---|---:|---:|---|",
        *[f"| {r['range'][0]:.2f}-{r['range'][1]:.2f} | {r['observed'].count} | {r['predicted']:.2f} | {r['observed'].text(1, '', 2)} |" for r in c["bins"]],
        "",
    ]
    text = "\n".join(lines)
    Path(path).write_text(text)
    return text
