"""The FCN (aer.learning.fcn): its rotation conventions (maps, the rotated network, rotated transitions) and its inputs."""

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from aer.geometry import NUM_DIRECTIONS, ROI, decode_action, encode_action
from aer.learning.fcn import FCNConfig, PushFCN, rotate_maps, rotate_transition


def test_rotate_maps_turns_content_from_rows_towards_columns():
    x = torch.zeros(1, 1, ROI, ROI)
    x[0, 0, 121, 111] = 1.0  # about 10 cells along +row (direction 0) from the centre (111.5, 111.5)
    y = rotate_maps(x, torch.tensor([math.pi / 2]))  # a quarter turn: direction 0 -> direction 4 (+col)
    assert divmod(int(y.argmax()), ROI) == (112, 121)  # offset (9.5, -0.5) from the centre -> (0.5, 9.5)
    assert torch.allclose(rotate_maps(y, torch.tensor([-math.pi / 2])), x, atol=1e-4)  # float32 grid coordinates


def test_rotated_fcn_is_equivariant_to_quarter_turns():
    torch.manual_seed(0)
    net = PushFCN(FCNConfig(directions="rotate", width=8, groups=4)).eval()
    height, target = torch.rand(1, 1, ROI, ROI) * 0.1, (torch.rand(1, 1, ROI, ROI) > 0.8).float()
    turn = torch.tensor([math.pi / 2])
    with torch.no_grad():
        q = net.q_maps(height, target)
        q_turned = net.q_maps(rotate_maps(height, turn), rotate_maps(target, turn))
    expected = rotate_maps(q, turn).roll(NUM_DIRECTIONS // 4, dims=1)  # direction k becomes k + 4
    inner = slice(8, ROI - 8)  # borders see zero padding differently
    assert torch.allclose(q_turned[..., inner, inner], expected[..., inner, inner], atol=1e-4)


def test_the_rotated_fcn_scores_the_roi_corners_in_every_direction_from_what_lies_there():
    """A push starting in a corner of the ROI gets a Q value in each of the 16 directions (the input is padded
    to its diagonal before it turns), and that value depends on the heights around it."""
    torch.manual_seed(0)
    net = PushFCN(FCNConfig(directions="rotate", width=8, groups=4)).eval()
    height, target = torch.zeros(1, 1, ROI, ROI), torch.zeros(1, 1, ROI, ROI)
    target[..., 100:120, 100:120] = 1.0
    corner = torch.tensor([[int(encode_action(k, 3, 3)) for k in range(NUM_DIRECTIONS)]])
    with torch.no_grad():
        empty = net.q_at(height, target, corner)
        height[..., :12, :12] = 0.08  # an object in that corner
        occupied = net.q_at(height, target, corner)
    assert (empty != 0).all() and ((occupied - empty).abs() > 1e-4).all()


def test_rotate_transition_moves_action_and_mask_together():
    mask = torch.zeros(1, NUM_DIRECTIONS * ROI * ROI, dtype=torch.bool)
    action = int(encode_action(1, 111 + 20, 111))
    mask[0, action] = True
    obs = {"height": torch.zeros(1, 1, ROI, ROI), "target_mask": torch.zeros(1, 1, ROI, ROI), "action_mask": mask}
    batch = TensorDict({**obs, "action": torch.tensor([action]), "next": dict(obs)}, [1])
    turned = rotate_transition(batch, torch.tensor([4]))  # a quarter turn
    direction, row, col = decode_action(int(turned["action"][0]))
    assert (int(direction), int(row), int(col)) == (5, 112, 131)  # offset (19.5, -0.5) -> (0.5, 19.5)
    assert bool(turned["action_mask"][0, int(turned["action"][0])]) and int(turned["action_mask"].sum()) == 1


def test_an_fcn_that_sees_object_edges_reads_a_third_map_and_refuses_to_run_without_it():
    from aer.vision.heightmap import boundaries

    top = -np.ones((6, 6), int)
    top[1:4, 1:4] = 2  # one 3 x 3 object
    edges = boundaries(top)
    assert edges[2, 2] == 0 and edges[1, 1] == 1 and edges[0, 1] == 1 and edges[5, 5] == 0  # inside, its rim, outside next to it, far
    assert edges.sum() == 9 - 1 + 12  # the object's 8 rim cells and the 12 cells just outside its sides
    net = PushFCN(FCNConfig(width=8, groups=4, object_edges=True)).eval()
    height, mask = torch.rand(1, 1, ROI, ROI), torch.zeros(1, 1, ROI, ROI)
    assert net.input_keys == ["height", "target_mask", "object_edges"]
    with torch.no_grad():
        assert net(height, mask, torch.ones(1, 1, ROI, ROI)).shape == (1, NUM_DIRECTIONS * ROI * ROI)
    with pytest.raises(ValueError, match="object_edges"):
        net(height, mask)
