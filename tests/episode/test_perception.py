"""Perception: heightmaps from the real camera, the push action mask, height change, reachability."""

import numpy as np
import pytest

from aer import geometry as G
from aer.episode.action_mask import ActionMaskConfig, push_action_mask
from aer.episode.perception import Perceiver, PerceptionConfig
from aer.skills.push import PushConfig
from aer.vision.heightmap import CameraFrame, height_change, make_heightmaps

FLAT = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]  # 90 deg about y: a box lies on its largest face
BOX_XY = (0.6, 0.1)
BOX_SIZE = (0.2134, 0.1640, 0.0718)  # proxy cracker box lying flat: extents along world x, y, z


def lone_box_scene():
    return {
        "format": "ae-reorient-scene", "version": 1, "asset_set": "proxy", "seed": None,
        "objects": [{"model_id": "003_cracker_box", "pose": [*BOX_XY, BOX_SIZE[2] / 2, *FLAT]}],
        "target_index": 0, "goal": {"xy": [0.3, -0.56], "yaw": 0.0},
    }


@pytest.fixture(scope="module")
def lone_box_obs():
    import gymnasium as gym

    from aer_tasks.envs import TASK_ID

    env = gym.make(TASK_ID, asset_set="proxy", num_objects=1)
    obs, _ = env.reset(options={"scene": lone_box_scene()})
    yield obs
    env.close()


def footprint(margin_cells: int) -> np.ndarray:
    """(448, 448) bool: cells whose centre lies inside the box's footprint grown by ``margin_cells``."""
    centres = G.cell_to_world(np.stack(np.meshgrid(np.arange(448), np.arange(448), indexing="ij"), -1))
    half = np.array(BOX_SIZE[:2]) / 2 + margin_cells * G.CELL_M
    return (np.abs(centres - BOX_XY) <= half).all(-1)


@pytest.mark.render
def test_lone_box_height_under_it_and_zero_elsewhere(lone_box_obs):
    maps = make_heightmaps(CameraFrame.from_observation(lone_box_obs))
    inside, outside = footprint(-1), ~footprint(+1)
    assert np.abs(maps.height[inside] - BOX_SIZE[2]).max() < 0.002
    assert np.abs(maps.height[outside]).max() < 0.002
    target_id = int(lone_box_obs["extra"]["target_seg_id"])
    mask = maps.mask_of(target_id)
    assert mask[inside].all() and not mask[outside].any()
    assert maps.observed.mean() > 0.9


@pytest.mark.render
def test_perceiver_finds_roi_and_valid_pushes_toward_a_lone_box(lone_box_obs):
    perceiver = Perceiver(PerceptionConfig())
    seen = perceiver.perceive(CameraFrame.from_observation(lone_box_obs), int(lone_box_obs["extra"]["target_seg_id"]))
    assert seen.target_seen and seen.any_valid_push
    centre = G.world_to_cell(np.array(BOX_XY))
    np.testing.assert_array_less(np.abs(seen.window.to_roi(centre) - 112), 2)
    assert perceiver.height_change(seen, seen) == 0


def test_reachability_map_covers_the_pile_not_the_far_edge():
    from aer.episode.reachability import push_heights, reachability_maps

    reach = reachability_maps(push_heights(PushConfig()))[0]  # at push height; the env's cached maps
    assert reach.shape == (448, 448)
    for xy, expected in (((0.45, 0.0), True), ((0.55, 0.2), True), ((0.94, 0.0), False), ((0.94, 0.44), False)):
        assert reach[tuple(G.world_to_cell(np.array(xy)))] == expected, xy


def test_reachability_maps_are_the_same_whatever_the_process_drew_before():
    """Two builds after other draws from the C library's ``rand()`` (mplib's IK restarts draw from it): the
    same maps. Unseeded, a process that had drawn first built other maps, and so other episodes (CI did)."""
    import ctypes

    from aer.episode.reachability import push_heights, reachability_maps

    heights = push_heights(PushConfig())
    maps = []
    for prior_seed in (7, 8):
        ctypes.CDLL(None).srand(prior_seed)
        maps.append(reachability_maps(heights, stride=16, use_cache=False))
    assert maps[0].shape == (2, 448, 448) and 0.2 < maps[0].mean() < 0.9  # the edge of reach crosses the grid
    np.testing.assert_array_equal(maps[0], maps[1])


def test_the_reachability_cache_key_holds_no_install_path(tmp_path, monkeypatch):
    """The resolved URDF names its meshes by paths relative to where the package is installed: two
    checkouts of the same code share one cache entry."""
    from aer.episode import reachability

    urdf = reachability.resolved_urdf_path().read_text()
    assert 'filename="../' in urdf
    keys = []
    for root in ("../../work/main/.venv", "../../../check/work/main/.venv"):
        moved = tmp_path / f"{len(keys)}.urdf"
        moved.write_text(urdf.replace('filename="../', f'filename="{root}/../'))
        monkeypatch.setattr(reachability, "resolved_urdf_path", lambda moved=moved: moved)
        keys.append(reachability._cache_path(reachability.push_heights(PushConfig()), 8).name)
    assert keys[0] == keys[1] != reachability._cache_path((PushConfig().height_m,), 8).name


def synthetic_scene():
    """Target block at the centre; a wall of 20 cm objects 10 cm beyond it along +x; open table elsewhere."""
    height = np.zeros((448, 448), np.float32)
    target = np.zeros((448, 448), bool)
    target[214:234, 214:234] = True
    height[target] = 0.05
    height[260:300, 150:300] = 0.20  # the wall
    return height, target


def test_action_mask_rejects_a_push_into_a_wall_and_accepts_one_from_open_table():
    height, target = synthetic_scene()
    window = G.roi_window(target)
    mask = push_action_mask(height, target, window, np.ones((448, 448), bool), ActionMaskConfig(), PushConfig())
    assert mask.shape == (16, 224, 224)
    toward_target = G.angle_to_direction(0.0)  # +x: from the open table below the target through it
    start = window.to_roi([224 - 70, 224])  # 14 cm before the target's centre, on free table
    assert mask[(toward_target, *start)]
    wall_start = window.to_roi([280, 224])  # on top of (inside) the wall
    assert not mask[:, wall_start[0], wall_start[1]].any()
    away = G.angle_to_direction(np.pi)  # from the same start, away from the target
    assert not mask[(away, *start)]


def test_action_mask_respects_reach_and_can_be_all_invalid():
    height, target = synthetic_scene()
    window = G.roi_window(target)
    nothing = push_action_mask(height, target, window, np.zeros((448, 448), bool), ActionMaskConfig(), PushConfig())
    assert not nothing.any()
    reach = np.ones((448, 448), bool)
    reach[:224] = False  # the rows on the robot's side unreachable: no push may start or end there
    mask = push_action_mask(height, target, window, reach, ActionMaskConfig(), PushConfig())
    rows = window.to_grid(np.stack(np.nonzero(mask.any(0)), -1))[:, 0]
    assert mask.any() and rows.min() >= 224


def test_height_change_counts_cells_beyond_the_threshold():
    before = np.zeros((224, 224), np.float32)
    after = before.copy()
    after[:10, :10] = 0.05
    after[20, 20] = 0.005  # below the 1 cm threshold
    assert height_change(before, after, 0.01) == 100
    region = np.zeros_like(before, bool)
    region[:5] = True
    assert height_change(before, after, 0.01, region) == 50
