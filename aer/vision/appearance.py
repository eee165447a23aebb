"""Up or down from colour: which of a pose estimate's geometric twins the RGB image supports.

A box's depth picture is the same under a half turn about a horizontal axis, so registration alone can
put it upside down, and the task's goal (upright, modulo yaw) then fails. Its print is not the same: the
YCB boxes' packaging differs top to bottom (in ``../shared/maniskill`` the upper half of the cracker and
sugar boxes has a second colour; ManiSkill's full download has the real textures). So each model surface
sample carries its mesh's colour, and a twin (the estimate turned by a symmetry of the class's geometry)
predicts a colour for every observed point. The twin whose prediction matches the observed colours best
wins, if it beats every twin that looks different by a margin; otherwise the choice is left to geometry
and flagged ``ambiguous`` (no cue in view), so the caller can look again.

Colours are compared as chromaticity, rgb / (r + g + b): shading scales a surface's colour, which
chromaticity ignores; and with a mix towards grey fitted per twin (:func:`mixed_error`), since white
light pulls colours towards grey. Errors are mean squared chromaticity residuals (unitless).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import trimesh

Verdict = Literal["resolved", "ambiguous", "none"]
"""'resolved': colour chose among twins that look different; 'ambiguous': twins that look different are
not told apart by the visible colours (geometry's choice kept); 'none': no cue to use (a one-colour model,
no colours observed, or every plausible twin looks the same)."""

SAME_LOOK = 0.005
"""Two twins whose predicted chromaticities differ by less than this (mean squared) look the same."""


@dataclass(frozen=True)
class TwinChoice:
    """Which twin the colours chose."""

    index: int
    """Index of the chosen twin in the list given."""
    verdict: Verdict
    margin: float
    """Colour error of the best different-looking twin minus the chosen one's (NaN when none looks different)."""


def face_colours(mesh: trimesh.Trimesh) -> np.ndarray | None:
    """(F, 3) float64 rgb in [0, 1] of each face (its own colour, else the mean of its vertices': a texture
    is sampled at the vertices' uv, a material gives its flat colour), or None when the mesh has no colour."""
    visual = mesh.visual
    if visual is None or visual.kind is None:
        return None
    if visual.kind == "face":
        return np.asarray(visual.face_colors, np.float64)[:, :3] / 255.0
    if visual.kind == "texture":
        as_colours = visual.to_color()
        if not as_colours.defined:  # a material without a texture image or uv: its one colour
            return np.tile(np.asarray(visual.material.main_color[:3], np.float64) / 255.0, (len(mesh.faces), 1))
        visual = as_colours
    return (np.asarray(visual.vertex_colors, np.float64)[:, :3] / 255.0)[mesh.faces].mean(axis=1)


def chromaticity(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) rgb (any scale) -> (N, 3) float64 chromaticity rgb / (r + g + b); black -> (1/3, 1/3, 1/3)."""
    rgb = np.asarray(rgb, np.float64)
    total = rgb.sum(axis=1, keepdims=True)
    return np.where(total > 0, rgb / np.maximum(total, 1e-12), 1.0 / 3.0)


def has_colour_cue(sample_chromaticity: np.ndarray | None) -> bool:
    """Whether a model's (M, 3) sample chromaticities vary enough for twins to look different."""
    return sample_chromaticity is not None and float(sample_chromaticity.var(axis=0).sum()) > SAME_LOOK


def mixed_error(predicted: np.ndarray, observed: np.ndarray) -> float:
    """How badly ``predicted`` (N, 3) chromaticities explain ``observed`` (N, 3) ones when the renderer
    mixes every colour with grey: the mean squared residual of ``observed - g ~ a (predicted - g)``, g =
    (1/3, 1/3, 1/3), one a in [0, 1] by least squares. White light and specular highlights do that mixing:
    the cracker box's red face renders at chromaticity (0.51, 0.26, 0.22) for an albedo of (0.75, 0.14,
    0.11), which a yellow prediction (0.49, 0.41, 0.10) cannot match for any a."""
    p, o = predicted - 1.0 / 3.0, observed - 1.0 / 3.0
    power = float(np.sum(p * p))
    mix = min(max(float(np.sum(p * o)) / power, 0.0), 1.0) if power > 0 else 0.0
    return float(np.mean(np.sum((o - mix * p) ** 2, axis=1)))


def choose_twin(predicted: list[np.ndarray], observed: np.ndarray, geometric_best: int, margin: float) -> TwinChoice:
    """Choose among twins by colour.

    ``predicted``: per twin, (N, 3) chromaticity it predicts at the N observed points (its matched model
    samples' colours); ``observed``: (N, 3) observed chromaticity; ``geometric_best``: the twin registration
    preferred. Twins that look the same as the colour winner are interchangeable for colour: among those,
    the geometric choice stands if it is one of them, else the winner. The winner must beat every
    different-looking twin by ``margin``, else the geometric best is kept and the verdict is 'ambiguous'.
    """
    errors = np.array([mixed_error(p, observed) for p in predicted])
    winner = int(np.argmin(errors))
    looks_same = np.array([np.mean(np.sum((p - predicted[winner]) ** 2, axis=1)) < SAME_LOOK for p in predicted])
    if looks_same.all():
        return TwinChoice(geometric_best, "none", float("nan"))
    gap = float(errors[~looks_same].min() - errors[winner])
    if gap < margin:
        return TwinChoice(geometric_best, "ambiguous", gap)
    return TwinChoice(geometric_best if looks_same[geometric_best] else winner, "resolved", gap)
