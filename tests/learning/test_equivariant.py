"""The C16-equivariant push FCN: turning the scene turns its Q maps and shifts their direction index."""

import math

import cv2
import numpy as np
import pytest
import torch

from aer.learning.fcn import FCNConfig, PushFCN, rotate_maps


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return PushFCN(FCNConfig(directions="equivariant", width=16)).eval()


def _smooth_scene() -> tuple[torch.Tensor, torch.Tensor]:
    """(1, 1, 224, 224) heights (two blurred boxes, metres) and the target's (1, 1, 224, 224) mask."""
    height, target = np.zeros((224, 224), np.float32), np.zeros((224, 224), np.float32)
    height[60:120, 80:150], height[130:170, 100:130], target[90:110, 70:100] = 0.1, 0.05, 1.0
    blur = lambda m: torch.as_tensor(cv2.GaussianBlur(m, (0, 0), 3))[None, None]  # noqa: E731
    return blur(height), blur(target)


@pytest.mark.parametrize("turns", [1, 2, 4])
def test_turning_the_scene_by_k_steps_turns_the_maps_and_shifts_the_directions_by_k(net, turns):
    """Within the middle of the ROI (away from the corners a turn brings in from outside), the Q maps of the
    turned scene are the turned maps of the scene with direction d moved to d + k, to within 10 % (about
    4 % measured at initialisation), and far closer than with any other shift."""
    height, target = _smooth_scene()
    angle = torch.tensor([turns * 2 * math.pi / 16])
    with torch.no_grad():
        maps = net.q_maps(height, target)
        turned = net.q_maps(rotate_maps(height, angle), rotate_maps(target, angle))
    expected = rotate_maps(maps, angle)
    middle = (slice(None), slice(None), slice(45, 179), slice(45, 179))
    scale = maps[middle].abs().mean()
    error = [float((expected.roll(s, 1) - turned)[middle].abs().mean() / scale) for s in range(16)]
    assert error[turns] < 0.10
    assert min(e for s, e in enumerate(error) if s != turns) > 3 * error[turns]


def test_its_q_at_pushes_reads_the_full_map_and_a_saved_model_loads_the_same(net, tmp_path):
    from aer.learning.model_io import load_model, save_model

    height, target = _smooth_scene()
    action = torch.tensor([[5, 224 * 224 * 7 + 1000, -1]])
    with torch.no_grad():
        full = net(height, target)
        at = net.q_at(height, target, action)
        save_model(net, net.config, tmp_path / "model.pt")
        again = load_model(tmp_path / "model.pt")(height, target)
    assert torch.equal(at[0, :2], full[0, action[0, :2]]) and at[0, 2] == 0
    assert torch.equal(again, full)
