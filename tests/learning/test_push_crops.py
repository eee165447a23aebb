"""The push-centred network (aer.learning.push_crops): its crops are in each push's frame, its Q is the same
when the scene and the push turn together, and it scores only the pushes it is given."""

import math

import pytest
import torch

from aer.geometry import ROI, encode_action
from aer.learning.fcn import FCNConfig, PushFCN, rotate_maps, turn_actions
from aer.learning.push_crops import CROP_PIXELS, FINE_AHEAD_CELLS, FINE_SIDE_CELLS, push_frame_grid


@pytest.mark.parametrize("direction", [0, 3, 4, 8, 13])
def test_the_fine_crop_shows_what_lies_ahead_of_the_push_where_the_push_frame_puts_it(direction):
    row, col, ahead, across = 100, 120, 30, 10  # a bump 30 cells ahead of the start and 10 to the push's +90 deg side
    angle = direction * 2 * math.pi / 16
    bump_row = round(row + ahead * math.cos(angle) - across * math.sin(angle))
    bump_col = round(col + ahead * math.sin(angle) + across * math.cos(angle))
    maps = torch.zeros(1, 1, ROI, ROI)
    maps[0, 0, bump_row - 1:bump_row + 2, bump_col - 1:bump_col + 2] = 1.0
    grid = push_frame_grid(torch.tensor([row]), torch.tensor([col]), torch.tensor([direction]), FINE_SIDE_CELLS, FINE_AHEAD_CELLS)
    crop = torch.nn.functional.grid_sample(maps, grid, align_corners=False)[0, 0]
    i, j = divmod(int(crop.argmax()), CROP_PIXELS)
    scale = FINE_SIDE_CELLS / CROP_PIXELS  # cells a pixel
    assert abs(i - ((ahead - FINE_AHEAD_CELLS) / scale + CROP_PIXELS / 2 - 0.5)) <= 1  # rounding the turned bump to cells
    assert abs(j - (across / scale + CROP_PIXELS / 2 - 0.5)) <= 1


def test_a_push_and_its_scene_turned_a_quarter_together_get_the_same_q():
    torch.manual_seed(0)
    net = PushFCN(FCNConfig(directions="crops", width=8, groups=4)).eval()
    height = torch.zeros(1, 1, ROI, ROI)
    height[0, 0, 60:110, 90:150] = 0.05  # a box beside the target
    target = torch.zeros(1, 1, ROI, ROI)
    target[0, 0, 100:124, 100:124] = 1.0
    action = torch.tensor([[encode_action(0, 40, 100), encode_action(5, 150, 60), encode_action(12, 112, 112), -1]])
    quarter = torch.tensor([4])  # exact on the grid: cells land on cells
    angle = quarter.float() * (2 * math.pi / 16)
    with torch.no_grad():
        q = net.q_at(height, target, action)
        turned = net.q_at(rotate_maps(height, angle), rotate_maps(target, angle), turn_actions(action, quarter))
    assert q[0, 3] == 0 and turned[0, 3] == 0  # padding
    assert torch.allclose(q, turned, atol=1e-4)  # the push's own frame does not turn with the scene
    assert len(set(q[0, :3].tolist())) == 3  # three pushes, three values


def test_each_push_is_scored_alone_whatever_else_is_in_the_batch():
    torch.manual_seed(0)
    net = PushFCN(FCNConfig(directions="crops", width=8, groups=4)).eval()
    height, target = torch.rand(2, 1, ROI, ROI) * 0.1, (torch.rand(2, 1, ROI, ROI) > 0.9).float()
    action = torch.tensor([[encode_action(2, 30, 40), encode_action(9, 200, 10)], [encode_action(2, 30, 40), -1]])
    with torch.no_grad():
        both = net.q_at(height, target, action)
        alone = net.q_at(height[1:], target[1:], action[1:, :1])
    assert torch.allclose(both[1, 0], alone[0, 0], atol=1e-5) and both[1, 1] == 0
    assert not torch.allclose(both[0, 0], both[1, 0])  # the same push in another scene


def test_a_crops_network_refuses_to_map_every_push():
    net = PushFCN(FCNConfig(directions="crops", width=8, groups=4))
    with pytest.raises(ValueError, match="q_at"):
        net(torch.zeros(1, 1, ROI, ROI), torch.zeros(1, 1, ROI, ROI))
