"""Choosing between a pose's geometric twins by colour (aer.vision.appearance), on hand-made colours."""

import numpy as np
import trimesh

from aer.vision.appearance import choose_twin, chromaticity, face_colours, has_colour_cue, mixed_error

RED, YELLOW = chromaticity(np.array([[0.8, 0.15, 0.12], [0.98, 0.82, 0.2]]))


def rendered(albedo: np.ndarray, mix: float) -> np.ndarray:
    """Chromaticities as a white-lit render gives them: the albedo's mixed towards grey by ``mix``."""
    return (1 - mix) / 3.0 + mix * albedo


def test_a_red_face_rendered_greyish_is_not_explained_by_yellow():
    observed = np.tile(rendered(RED, 0.44), (50, 1))
    assert mixed_error(np.tile(RED, (50, 1)), observed) < 1e-12
    assert mixed_error(np.tile(YELLOW, (50, 1)), observed) > 0.01


def test_the_twin_whose_halves_match_the_view_wins_even_against_geometry():
    upright = np.array([RED] * 30 + [YELLOW] * 30)  # twin 0 predicts red below, yellow above
    flipped = upright[::-1]
    observed = rendered(flipped, 0.5) + np.random.default_rng(0).normal(0, 0.005, flipped.shape)
    choice = choose_twin([upright, flipped], observed, geometric_best=0, margin=0.005)
    assert (choice.index, choice.verdict) == (1, "resolved")
    assert choice.margin > 0.005


def test_twins_that_look_the_same_leave_the_choice_to_geometry():
    same = np.tile(RED, (40, 1))
    choice = choose_twin([same, same.copy()], rendered(same, 0.5), geometric_best=1, margin=0.005)
    assert (choice.index, choice.verdict) == (1, "none")


def test_colours_that_fit_both_twins_equally_are_ambiguous():
    a = np.array([RED] * 20 + [YELLOW] * 20)
    b = np.array([YELLOW] * 20 + [RED] * 20)
    grey = np.full((40, 3), 1.0 / 3.0)  # nothing of either colour in view (e.g. a highlight)
    choice = choose_twin([a, b], grey, geometric_best=1, margin=0.005)
    assert (choice.index, choice.verdict) == (1, "ambiguous")


def test_face_colours_follow_the_materials_and_a_plain_mesh_has_no_cue():
    box = trimesh.creation.box(extents=(1, 1, 2))
    box.visual.face_colors = np.where(box.triangles_center[:, 2:] > 0, [250, 209, 51, 255], [204, 38, 31, 255])
    colours = face_colours(box)
    top = box.triangles_center[:, 2] > 0
    assert np.allclose(colours[top], [250 / 255, 209 / 255, 51 / 255]) and np.allclose(colours[~top], [0.8, 38 / 255, 31 / 255])
    assert has_colour_cue(chromaticity(colours))
    assert not has_colour_cue(chromaticity(np.tile([0.5, 0.5, 0.5], (12, 1))))
