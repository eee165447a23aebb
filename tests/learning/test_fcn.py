"""The FCN's rotation conventions (aer.learning.fcn): maps, the rotated network, and rotated transitions."""

import math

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
