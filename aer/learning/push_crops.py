"""A push-centred Q-network: each candidate push scored from the maps turned into that push's own frame.

The FCN predicts a whole Q map from one view of the ROI, so it must learn where each push starts and which
way it goes from the layout of its output. This network instead looks at the scene as the push sees it,
VPG's rotation taken one step further (turned and moved): for a push from ROI cell (row, col) in direction
k, the input maps are resampled on a grid turned by k x 22.5 deg and centred on the push, at two scales:

- ``fine``: :data:`FINE_SIDE_CELLS` cells (2 cells a pixel) from just behind the start to the push's end,
  where the suction cup meets the objects;
- ``coarse``: :data:`COARSE_SIDE_CELLS` cells (7 a pixel) about the start, the whole ROI whatever the
  start: where the target lies, what stands behind the objects pushed.

Each scale has its own small CNN (stride-2 stages, no pooling: the features keep where things are in the
push's frame); their flattened features, with the target's visible centroid in the push's frame, go to an
MLP that gives the push's Q. A third input channel marks the cells inside the ROI (outside it nothing is seen).

Interface: :meth:`PushCropNet.q_at` as ``PushFCN.q_at``: (B, C, 224, 224) input maps and (B, K) flat actions
(-1: padding, Q 0) -> (B, K). Cost: about 40 MFLOP a push, so it scores a few hundred candidate pushes per
decision, not the 802,816 of the whole action map.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from aer.geometry import NUM_DIRECTIONS, ROI

CROP_PIXELS = 64
"""Side of each crop, pixels."""
FINE_SIDE_CELLS = 128
"""Side of the fine crop, ROI cells (2 mm): 256 mm."""
FINE_AHEAD_CELLS = 48
"""The fine crop's centre lies this far ahead of the push's start, cells (the push is 100 cells long)."""
COARSE_SIDE_CELLS = 448
"""Side of the coarse crop, cells: twice the ROI, so the whole ROI is in it from any start."""


def push_frame_grid(row: torch.Tensor, col: torch.Tensor, direction: torch.Tensor, side: float, ahead: float) -> torch.Tensor:
    """(N, P, P, 2) ``grid_sample`` coordinates (x = col, y = row, in [-1, 1] over the 224-cell ROI) of N
    crops: pixel (i, j) lies ``(i + 0.5 - P/2) side/P + ahead`` cells along the push (direction ``direction``,
    angle k x 22.5 deg from +row towards +col) from its start cell (``row``, ``col``), and ``(j + 0.5 - P/2)
    side/P`` cells across it (towards the direction +90 deg). All inputs (N,); P is :data:`CROP_PIXELS`."""
    steps = (torch.arange(CROP_PIXELS, dtype=torch.float32) + 0.5 - CROP_PIXELS / 2) * (side / CROP_PIXELS)
    along, across = steps[:, None] + ahead, steps[None, :]  # (P, 1), (1, P)
    angle = direction.to(torch.float32) * (2 * math.pi / NUM_DIRECTIONS)
    cos, sin = torch.cos(angle)[:, None, None], torch.sin(angle)[:, None, None]
    cell_row = row.to(torch.float32)[:, None, None] + along * cos - across * sin
    cell_col = col.to(torch.float32)[:, None, None] + along * sin + across * cos
    return torch.stack([(cell_col + 0.5) / ROI * 2 - 1, (cell_row + 0.5) / ROI * 2 - 1], -1)


def _stage(cin: int, cout: int, groups: int, stride: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False), nn.GroupNorm(groups, cout), nn.ReLU(inplace=True))


def _encoder(cin: int, width: int, groups: int) -> nn.Sequential:
    """(N, cin, 64, 64) -> (N, 4 width x 4 x 4) flattened features."""
    w1, w2, w3 = width, 2 * width, 4 * width
    return nn.Sequential(_stage(cin, w1, groups, 2), _stage(w1, w2, groups, 2), _stage(w2, w2, groups, 1), _stage(w2, w3, groups, 2),
                         _stage(w3, w3, groups, 2), nn.Flatten())


class PushCropNet(nn.Module):
    """Q of given pushes from push-centred crops of the input maps (see the module docstring)."""

    def __init__(self, in_channels: int, width: int, groups: int):
        super().__init__()
        features = 4 * width * (CROP_PIXELS // 16) ** 2
        self.fine, self.coarse = _encoder(in_channels + 1, width, groups), _encoder(in_channels + 1, width, groups)
        self.head = nn.Sequential(nn.Linear(2 * features + 3, 8 * width), nn.ReLU(inplace=True), nn.Linear(8 * width, 1))

    def q_at(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(B, K) Q values of (B, K) flat actions (-1: padding, Q 0) on the (B, C, 224, 224) input maps
        (channel 1: the 0/1 target mask)."""
        valid = action >= 0
        q = torch.zeros(action.shape, dtype=x.dtype)
        if not valid.any():
            return q
        state = torch.arange(len(action))[:, None].expand_as(action)[valid]
        flat = action[valid]
        direction, cell = flat // (ROI * ROI), flat % (ROI * ROI)
        row, col = cell // ROI, cell % ROI
        maps = torch.cat([x, torch.ones_like(x[:, :1])], 1)[state]  # the last channel: inside the ROI
        crops = [torch.nn.functional.grid_sample(maps, push_frame_grid(row, col, direction, side, ahead), mode="bilinear", padding_mode="zeros",
                                                 align_corners=False) for side, ahead in ((FINE_SIDE_CELLS, FINE_AHEAD_CELLS), (COARSE_SIDE_CELLS, 0.0))]
        features = torch.cat([self.fine(crops[0]), self.coarse(crops[1]), self._target_offset(x[:, 1], state, row, col, direction)], 1)
        return q.masked_scatter(valid, self.head(features)[:, 0].to(x.dtype))

    @staticmethod
    def _target_offset(target_mask: torch.Tensor, state: torch.Tensor, row: torch.Tensor, col: torch.Tensor, direction: torch.Tensor) -> torch.Tensor:
        """(N, 3): the visible target's centroid in each push's frame, (along, across) / 224 cells, and 1 if
        any of the target is seen (else the offsets are 0)."""
        cells = torch.arange(ROI, dtype=torch.float32)
        area = target_mask.sum((1, 2))
        seen = area > 0
        centre_row = (target_mask.sum(2) * cells).sum(1) / area.clamp(min=1)
        centre_col = (target_mask.sum(1) * cells).sum(1) / area.clamp(min=1)
        d_row, d_col = centre_row[state] - row.to(torch.float32), centre_col[state] - col.to(torch.float32)
        angle = direction.to(torch.float32) * (2 * math.pi / NUM_DIRECTIONS)
        along = (d_row * torch.cos(angle) + d_col * torch.sin(angle)) / ROI
        across = (-d_row * torch.sin(angle) + d_col * torch.cos(angle)) / ROI
        return torch.stack([along, across, torch.ones_like(along)], 1) * seen[state, None]
