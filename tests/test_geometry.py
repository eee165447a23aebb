"""Geometry: grid <-> world, the ROI rule at every border, directions and the flat action index."""

import numpy as np
import pytest

from aer import geometry as G
from aer_tasks.layout import WORKSPACE_BOUNDS


def test_grid_spans_the_workspace_at_2mm():
    assert (G.GRID, G.ROI, G.CELL_M) == (448, 224, 0.002)
    corners = G.cell_to_world([[0, 0], [447, 447]])
    np.testing.assert_allclose(corners[0], WORKSPACE_BOUNDS[:, 0] + 0.001)
    np.testing.assert_allclose(corners[1], WORKSPACE_BOUNDS[:, 1] - 0.001)


def test_cell_world_cell_round_trip():
    rng = np.random.default_rng(0)
    cells = rng.integers(0, 448, size=(1000, 2))
    np.testing.assert_array_equal(G.world_to_cell(G.cell_to_world(cells)), cells)
    window = G.RoiWindow(100, 37)
    roi_cells = rng.integers(0, 224, size=(100, 2))
    np.testing.assert_array_equal(window.world_to_cell(window.cell_to_world(roi_cells)), roi_cells)


def mask_with_blob(row, col, half=5):
    mask = np.zeros((448, 448), bool)
    mask[max(row - half, 0) : row + half + 1, max(col - half, 0) : col + half + 1] = True
    return mask


@pytest.mark.parametrize(
    "centre, expected",
    [
        ((224, 224), (112, 112)),  # centred: centroid - 112
        ((20, 224), (0, 112)),  # near row 0: clamped to the top border
        ((440, 224), (224, 112)),  # near row 447: clamped to 448 - 224
        ((224, 3), (112, 0)),  # left border
        ((224, 446), (112, 224)),  # right border
        ((0, 447), (0, 224)),  # a corner clamps both
    ],
)
def test_roi_rule_clamps_at_all_borders(centre, expected):
    window = G.roi_window(mask_with_blob(*centre))
    assert (window.row0, window.col0) == expected
    assert window.crop(np.zeros((448, 448))).shape == (224, 224)


def test_roi_of_an_unseen_target_is_none():
    assert G.roi_window(np.zeros((448, 448), bool)) is None


def test_directions_are_16_steps_of_22_5_degrees():
    np.testing.assert_allclose(np.degrees(G.direction_angle(np.arange(16))), np.arange(16) * 22.5)
    np.testing.assert_allclose(G.direction_vector(4), [0.0, 1.0], atol=1e-12)  # 90 deg: +y, i.e. +col
    assert G.angle_to_direction(np.radians(-22.5)) == 15


def test_action_index_round_trips_and_rejects_out_of_range():
    k, r, c = np.meshgrid(np.arange(16), [0, 7, 223], [0, 99, 223], indexing="ij")
    flat = G.encode_action(k, r, c)
    assert flat.max() == 16 * 224 * 224 - 1 and len(np.unique(flat)) == flat.size
    for got, want in zip(G.decode_action(flat), (k, r, c)):
        np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match="out of range"):
        G.decode_action(16 * 224 * 224)
