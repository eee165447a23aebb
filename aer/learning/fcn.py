"""The push Q-network: a compact fully convolutional network over the ROI heightmaps, one Q value per
(push direction, ROI cell), trained from scratch (no pretrained weights can be fetched here).

Three ways to handle the 16 push directions (``FCNConfig.directions``):

- ``"rotate"`` (the paper's / VPG's): the input is rotated 16 times so that each push direction points
  along +row (direction 0), one batched pass predicts a single Q map per rotation, and each map is rotated
  back. Equivariant by construction; 16x the compute.
- ``"channels"``: 16 output channels on the unrotated input; rotation equivariance is learned from
  augmentation (:func:`rotate_transition`: rotate the observation by k x 22.5 deg, shift the direction by k).
- ``"equivariant"``: 16 output channels from a C16-steerable network (``aer.learning.equivariant``, needs
  ``escnn``): one pass, and the rotation symmetry built in rather than learned.
- ``"crops"``: no Q map; each given push is scored from crops of the maps turned and moved into its own
  frame (``aer.learning.push_crops``): :meth:`PushFCN.q_at` only, about 40 MFLOP a push.

Inputs are the env's keys ``height`` and ``target_mask``, (B, 1, 224, 224) float32 or unbatched (1, 224, 224)
(the collector may call the policy without a batch dimension); then, in :attr:`PushFCN.input_keys`' order,
the extra maps that only pre-training provides so far (levers of issue 37, tried on validation):
``object_edges`` (``FCNConfig.object_edges``, 0/1: the outlines of the objects in the top view,
``aer.vision.heightmap.boundaries``) and ``target_footprint`` (``FCNConfig.target_footprint``, 0/1: the
target's whole footprint in the top view, from its true pose: privileged, a diagnostic of what the
observation hides).
Output: (B, 16 * 224 * 224) float32 Q values
flattened as ``aer.geometry.encode_action`` (direction-major). GroupNorm only: BatchNorm breaks on
unbatched calls and on batch size 1.

Rotation convention: maps are indexed (row, col) = (world x, world y); direction k points along angle
k x 22.5 deg from +row towards +col (``aer.geometry.direction_vector``). :func:`rotate_maps` by angle a moves
content at offset d from the map centre to offset R(a) d, so a push in direction k becomes one in k + a/22.5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import torch
from torch import nn
from torch.nn import functional as F

from aer.config import check
from aer.geometry import NUM_DIRECTIONS, ROI

EXTRA_INPUTS = ("object_edges", "target_footprint")
"""The optional input maps, in the order the network reads them (each an ``FCNConfig`` flag of that name)."""
HEIGHT_SCALE_M = 0.2
"""Heights are divided by this before entering the network (objects are at most ~0.3 m tall), metres."""


@dataclass(frozen=True)
class FCNConfig:
    """Architecture of the push Q-network."""

    directions: Literal["rotate", "channels", "equivariant", "crops"] = "rotate"
    """'rotate' (the paper's and VPG's: 16 rotated passes; the shipped model), 'channels' (16 output
    channels + rotation augmentation: about 7x faster a decision, not a better ranking on validation:
    ``results/learned/README.md``) or 'equivariant' (16 output channels of a C16-steerable network; needs
    ``escnn``) or 'crops' (each push scored in its own frame, ``aer.learning.push_crops``: ``q_at`` only)."""
    width: int = 16
    """Channels of the first stage; stages have width, 2 x width, 4 x width ('equivariant': a multiple of
    16, each 16 channels one regular field)."""
    groups: int = 8
    """GroupNorm groups per normalisation layer."""
    object_edges: bool = False
    """Also see the objects' outlines in the top view (an input channel; pre-training only so far)."""
    target_footprint: bool = False
    """Also see the target's whole footprint in the top view, hidden parts included (an input channel from the
    target's true pose: privileged, so pre-training's diagnostic of what the observation hides; no policy
    has it)."""

    def __post_init__(self):
        check(self.directions in ("rotate", "channels", "equivariant", "crops"), "directions",
              f"must be 'rotate', 'channels', 'equivariant' or 'crops', got {self.directions!r}")
        check(self.width >= 8 and self.width % self.groups == 0, "width", f"must be >= 8 and divisible by groups ({self.groups})")
        check(self.directions != "equivariant" or self.width % NUM_DIRECTIONS == 0, "width",
              f"must be a multiple of {NUM_DIRECTIONS} with directions 'equivariant' (one regular field per 16 channels), got {self.width}")


def _conv(cin: int, cout: int, groups: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=dilation, dilation=dilation, bias=False),
        nn.GroupNorm(groups, cout),
        nn.ReLU(inplace=True),
    )


class _Residual(nn.Module):
    def __init__(self, channels: int, groups: int, dilation: int):
        super().__init__()
        self.body = nn.Sequential(_conv(channels, channels, groups, dilation=dilation), _conv(channels, channels, groups, dilation=dilation))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


class _UNet(nn.Module):
    """(B, in_channels, H, W) -> (B, out, H, W): three stride-2 stages, a dilated residual bottleneck at 1/8, a
    skip-connected decoder to 1/4 resolution, and a bilinear upsampling of the Q maps to full resolution
    (as VPG predicts coarse and upsamples; a push's effect varies little over 4 cells = 8 mm). The
    receptive field covers the whole 224-cell ROI."""

    def __init__(self, out_channels: int, width: int, groups: int, in_channels: int = 2):
        super().__init__()
        w1, w2, w3 = width, 2 * width, 4 * width
        self.down1, self.down2, self.down3 = _conv(in_channels, w1, groups, 2), _conv(w1, w2, groups, 2), _conv(w2, w3, groups, 2)
        self.bottleneck = nn.Sequential(_Residual(w3, groups, 2), _Residual(w3, groups, 4))
        self.up = _conv(w3 + w2, w2, groups)
        self.head = nn.Conv2d(w2, out_channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        d2 = self.down2(self.down1(x))
        y = self.bottleneck(self.down3(d2))
        y = self.up(torch.cat([_upsample(y, d2), d2], 1))
        return _upsample(self.head(y), x)


def _upsample(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return F.interpolate(x, size=like.shape[-2:], mode="bilinear", align_corners=False)


class PushFCN(nn.Module):
    """Q values of every push: ``forward(height, target_mask) -> (B, 16 * 224 * 224)`` (see the module docstring)."""

    def __init__(self, config: FCNConfig = FCNConfig()):
        super().__init__()
        self.config = config
        in_channels = len(self.input_keys)
        if config.directions == "equivariant":
            from aer.learning.equivariant import EquivariantUNet

            self.net = EquivariantUNet(config.width, in_channels)
        elif config.directions == "crops":
            from aer.learning.push_crops import PushCropNet

            self.net = PushCropNet(in_channels, config.width, config.groups)
        else:
            self.net = _UNet(1 if config.directions == "rotate" else NUM_DIRECTIONS, config.width, config.groups, in_channels)

    @property
    def input_keys(self) -> list[str]:
        """The observation keys the network reads, in ``forward``'s order."""
        return ["height", "target_mask"] + [key for key in EXTRA_INPUTS if getattr(self.config, key)]

    def forward(self, height: torch.Tensor, target_mask: torch.Tensor, *extra: torch.Tensor) -> torch.Tensor:
        if self.config.directions == "crops":
            raise ValueError("a 'crops' network scores given pushes (q_at), not the whole action map")
        unbatched = height.dim() == 3
        x = self._input(height, target_mask, extra)
        q = self._rotated(x) if self.config.directions == "rotate" else self.net(x)
        q = q.reshape(q.shape[0], -1)
        return q[0] if unbatched else q

    def q_maps(self, height: torch.Tensor, target_mask: torch.Tensor, *extra: torch.Tensor) -> torch.Tensor:
        """(B, 16, 224, 224) Q values (for images and analysis)."""
        return self(height, target_mask, *extra).reshape(-1, NUM_DIRECTIONS, ROI, ROI)

    def q_at(self, height: torch.Tensor, target_mask: torch.Tensor, action: torch.Tensor, *extra: torch.Tensor) -> torch.Tensor:
        """(B, K) Q values of (B, K) flat actions (-1: padding, Q 0) on (B, 1, 224, 224) inputs.

        The same values as ``forward(...).gather``; in ``rotate`` mode only the rotations that some valid
        action of a state points along are computed (a state with pushes in 6 directions costs 6 passes)."""
        if self.config.directions == "crops":
            return self.net.q_at(self._input(height, target_mask, extra), action)
        valid = action >= 0
        safe = action.clamp(min=0)
        if self.config.directions != "rotate":
            return torch.where(valid, self(height, target_mask, *extra).gather(1, safe), 0.0)
        if not valid.any():
            return torch.zeros(action.shape, dtype=height.dtype)
        x = self._input(height, target_mask, extra)
        direction, cell = safe // (ROI * ROI), safe % (ROI * ROI)
        pairs = torch.unique(torch.stack([torch.arange(len(action))[:, None].expand_as(action)[valid], direction[valid]], 1), dim=0)
        angles = -pairs[:, 1].to(x.dtype) * (2 * math.pi / NUM_DIRECTIONS)
        maps = turned_pass(self.net, x[pairs[:, 0]], angles).reshape(len(pairs), -1)  # (P, 224 * 224)
        slot = torch.full((len(action), NUM_DIRECTIONS), -1, dtype=torch.long)
        slot[pairs[:, 0], pairs[:, 1]] = torch.arange(len(pairs))
        rows = slot.gather(1, direction).clamp(min=0)
        return torch.where(valid, maps[rows, cell], 0.0)

    def _input(self, height: torch.Tensor, target_mask: torch.Tensor, extra: tuple[torch.Tensor, ...]) -> torch.Tensor:
        """(B, C, 224, 224): heights scaled, the target mask, and the extra maps of :attr:`input_keys`."""
        if len(extra) != len(self.input_keys) - 2:
            raise ValueError(f"this FCN reads {self.input_keys}, which only pre-training provides beyond the first two so far: pass them")
        maps = [height, target_mask, *extra]
        if height.dim() == 3:
            maps = [m[None] for m in maps]
        return torch.cat([maps[0] / HEIGHT_SCALE_M, *maps[1:]], 1)

    def _rotated(self, x: torch.Tensor) -> torch.Tensor:
        b = x.shape[0]
        angles = -torch.arange(NUM_DIRECTIONS, dtype=x.dtype) * (2 * math.pi / NUM_DIRECTIONS)
        # turn the scene by -k x 22.5 deg so that direction k points along direction 0, predict, turn back
        q = turned_pass(self.net, x.repeat_interleave(NUM_DIRECTIONS, 0), angles.repeat(b))
        return q.reshape(b, NUM_DIRECTIONS, *x.shape[-2:])


def turned_pass(net, x: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """``net``'s (N, C, H, W) maps of the (N, C_in, H, W) square maps ``x`` seen turned by ``angles`` (N,) radians,
    turned back. As VPG does, ``x`` is first zero-padded to its diagonal, so no cell leaves the map when it
    turns and every cell gets a prediction (unpadded, the 12 % of a 224-cell ROI's pushes that start in
    its corners came back as Q = 0 in the turned directions); the padding is cropped off after. The padded
    side is a multiple of 8 (224 -> 320), so the network's three stride-2 stages see even sides."""
    pad = 4 * math.ceil(x.shape[-1] * math.sqrt(2) / 8) - x.shape[-1] // 2  # (even sides)
    padded = F.pad(x, (pad, pad, pad, pad))
    return rotate_maps(net(rotate_maps(padded, angles)), -angles)[..., pad:-pad, pad:-pad]


def rotate_maps(maps: torch.Tensor, angles: torch.Tensor, mode: str = "bilinear") -> torch.Tensor:
    """Turn (N, C, H, W) maps about their centre by ``angles`` (N,) radians (from +row towards +col);
    cells that come from outside the map are 0."""
    cos, sin = torch.cos(angles), torch.sin(angles)
    # affine_grid maps output (x = col, y = row) to input coordinates: the inverse rotation, in (col, row) order
    theta = torch.stack([torch.stack([cos, -sin, torch.zeros_like(cos)], -1), torch.stack([sin, cos, torch.zeros_like(cos)], -1)], 1)
    grid = F.affine_grid(theta.to(maps.dtype), list(maps.shape), align_corners=False)
    return F.grid_sample(maps, grid, mode=mode, padding_mode="zeros", align_corners=False)


def rotate_transition(batch, k: torch.Tensor):
    """Rotation augmentation of a (B,) batch of transitions by ``k`` (B,) steps of 22.5 deg; returns a rotated copy.

    Rotates ``height``/``target_mask`` of the observation and of ``next`` (when the batch has one), the action
    masks (direction index shifted by k, nearest-cell rotation) and the action (its cell turned about the ROI centre, its direction
    shifted by k). Actions whose turned cell leaves the ROI or lands on an invalid cell keep k = 0.
    """
    batch = batch.clone()
    angles = k.to(torch.float32) * (2 * math.pi / NUM_DIRECTIONS)
    flat = turn_actions(batch["action"][:, None], k)[:, 0]
    new_mask = _rotate_action_mask(batch["action_mask"], angles, k)
    keep = (flat >= 0) & new_mask.gather(1, flat.clamp(min=0)[:, None])[:, 0]
    angles, k = torch.where(keep, angles, 0.0), torch.where(keep, k, 0)
    for prefix in ((), ("next",)) if "next" in batch.keys() else ((),):
        for key in ("height", "target_mask"):
            batch[prefix + (key,)] = rotate_maps(batch[prefix + (key,)], angles)
        batch[prefix + ("action_mask",)] = _rotate_action_mask(batch[prefix + ("action_mask",)], angles, k)
    batch["action"] = torch.where(keep, flat, batch["action"])
    return batch


def turn_actions(action: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """(B, K) flat actions turned with their maps by ``k`` (B,) x 22.5 deg about the ROI centre (as
    :func:`rotate_maps` turns them): the start cell turned (rounded to the nearest cell), the direction
    shifted by k. An action whose turned cell leaves the ROI, or a -1 (padding), gives -1."""
    from aer.geometry import decode_action, encode_action

    angles = k.to(torch.float32) * (2 * math.pi / NUM_DIRECTIONS)
    valid = action >= 0
    direction, row, col = (torch.as_tensor(v) for v in decode_action(action.clamp(min=0).numpy()))
    centre = (ROI - 1) / 2
    cos, sin = torch.cos(angles)[:, None], torch.sin(angles)[:, None]
    new_row = torch.round(centre + cos * (row - centre) - sin * (col - centre)).long()
    new_col = torch.round(centre + sin * (row - centre) + cos * (col - centre)).long()
    inside = valid & (new_row >= 0) & (new_row < ROI) & (new_col >= 0) & (new_col < ROI)
    new_dir = (direction + k[:, None]) % NUM_DIRECTIONS
    turned = torch.as_tensor(encode_action(new_dir.numpy(), new_row.clamp(0, ROI - 1).numpy(), new_col.clamp(0, ROI - 1).numpy()))
    return torch.where(inside, turned, -1)


def _rotate_action_mask(mask: torch.Tensor, angles: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """(B, 16 * 224 * 224) bool masks turned by ``angles`` (B,): cells rotated (nearest), directions shifted by k (B,)."""
    b = mask.shape[0]
    maps = rotate_maps(mask.reshape(b, NUM_DIRECTIONS, ROI, ROI).to(torch.float32), angles, mode="nearest") > 0.5
    index = (torch.arange(NUM_DIRECTIONS)[None] - k[:, None]) % NUM_DIRECTIONS  # new direction d holds old d - k
    return maps.gather(1, index[:, :, None, None].expand(-1, -1, ROI, ROI)).reshape(b, -1)
