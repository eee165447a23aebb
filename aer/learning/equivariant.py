"""A C16-equivariant push U-Net (``FCNConfig.directions = "equivariant"``), built from ``escnn``'s steerable
convolutions: one pass on the unrotated ROI gives the 16 directions' Q maps, and turning the input by
22.5 deg turns the maps and shifts the direction index by one, by construction (the symmetry that the
``rotate`` mode buys with 16 passes and the ``channels`` mode learns from augmentation). Equivariant
spatial-action Q-learning (Wang, Kohler, Platt, Walters, CoRL 2021) is the anchor.

The layout is :class:`aer.learning.fcn._UNet`'s: three stride-2 stages (a stride-1 convolution, then
escnn's antialiased pooling), a residual bottleneck at 1/8 (undilated: a dilated filter aliases away the
equivariance off the quarter turns), a skip-connected decoder to 1/4 and a bilinear upsampling; inputs
are padded to odd sides so the strided grids keep the centre. The two input maps are scalar (trivial)
fields; every hidden feature is a regular field of C16 (16 channels that the rotation permutes
cyclically); the head is one regular field, whose channel k is direction k's Q map. Normalisation is a
GroupNorm with one group per field and one scale and shift per field, so it commits to no direction.
Equivariance is approximate on the grid, as every steerable CNN's: at initialisation a turn by 22.5 or
45 deg of a smooth scene gives the shifted maps to about 4 % (``tests/learning/test_equivariant.py``).

``escnn`` is an optional dependency (``pip install -e .[equivariant]``; its ``py3nj`` builds from source
with a Fortran compiler: ``apt-get install gfortran``).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from aer.geometry import NUM_DIRECTIONS

KERNEL = 5
"""Filter size of the steerable convolutions, cells (a 3 x 3 filter holds too few rings for 16 angles)."""


def _escnn():
    try:
        import escnn
    except ImportError as error:
        raise ImportError("FCNConfig.directions='equivariant' needs escnn: pip install -e .[equivariant] "
                          "(its py3nj builds with a Fortran compiler: apt-get install gfortran)") from error
    return escnn


class _FieldNorm(nn.Module):
    """GroupNorm over (B, fields x 16, H, W) regular features, one group and one affine pair per field."""

    def __init__(self, fields: int):
        super().__init__()
        self.fields = fields
        self.weight, self.bias = nn.Parameter(torch.ones(fields)), nn.Parameter(torch.zeros(fields))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.group_norm(x, self.fields)
        per_channel = lambda p: p.repeat_interleave(NUM_DIRECTIONS)[None, :, None, None]  # noqa: E731
        return x * per_channel(self.weight) + per_channel(self.bias)


class _SteerableConv(nn.Module):
    """escnn's C16-steerable filter basis and weights, convolved with ``F.conv2d`` on plain tensors, the
    filter expanded at every call. (escnn's own ``R2Conv`` caches its filter as a buffer in eval mode and
    deletes it in train mode; TorchRL's functional loss swaps a fixed set of parameters and buffers into
    the module, so the changing set breaks it.)"""

    def __init__(self, space, in_reprs: list, fields_out: int, kernel: int, bias: bool = False):
        super().__init__()
        enn = _escnn().nn
        conv = enn.R2Conv(enn.FieldType(space, in_reprs), enn.FieldType(space, [space.regular_repr] * fields_out), kernel, bias=False)
        self.basis, self.weights = conv.basisexpansion, conv.weights
        self.kernel = kernel
        self.bias = nn.Parameter(torch.zeros(fields_out)) if bias else None  # one per field: no direction preferred

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        weight = self.basis(self.weights)
        weight = weight.reshape(*weight.shape[:2], self.kernel, self.kernel)
        bias = None if self.bias is None else self.bias.repeat_interleave(NUM_DIRECTIONS)
        return F.conv2d(x, weight, bias, padding=self.kernel // 2)


class _Stage(nn.Module):
    """A steerable convolution (then, with ``stride`` 2, escnn's antialiased average pooling), its field norm
    and a ReLU (equivariant: it acts on each channel alone). Input: ``scalars_in`` scalar maps, or
    ``fields_in`` regular fields."""

    def __init__(self, space, fields_in: int | None, fields_out: int, stride: int = 1, scalars_in: int = 0):
        super().__init__()
        enn = _escnn().nn
        in_reprs = [space.trivial_repr] * scalars_in if fields_in is None else [space.regular_repr] * fields_in
        self.conv = _SteerableConv(space, in_reprs, fields_out, KERNEL)
        self.out_type = enn.FieldType(space, [space.regular_repr] * fields_out)
        self.pool = enn.PointwiseAvgPoolAntialiased2D(self.out_type, sigma=0.66, stride=stride) if stride > 1 else None
        self.norm = _FieldNorm(fields_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.conv(x)
        if self.pool is not None:
            y = self.pool(self.out_type(y)).tensor
        return F.relu(self.norm(y))


class EquivariantUNet(nn.Module):
    """(B, in_channels, H, W) scalar maps -> (B, 16, H, W) Q maps, channel k = direction k; ``width``: channels
    of the first stage (a multiple of 16: ``width / 16`` regular fields), then 2x and 4x."""

    def __init__(self, width: int, in_channels: int = 2):
        super().__init__()
        space = _escnn().gspaces.rot2dOnR2(N=NUM_DIRECTIONS)
        f1 = width // NUM_DIRECTIONS
        f2, f3 = 2 * f1, 4 * f1
        self.down1 = _Stage(space, None, f1, stride=2, scalars_in=in_channels)
        self.down2, self.down3 = _Stage(space, f1, f2, stride=2), _Stage(space, f2, f3, stride=2)
        self.bottleneck = nn.ModuleList([_Stage(space, f3, f3) for _ in range(4)])  # two residual pairs; undilated: a dilated filter aliases off the quarter turns
        self.up = _Stage(space, f3 + f2, f2)
        self.head = _SteerableConv(space, [space.regular_repr] * f2, 1, 1, bias=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-2:]
        x = F.pad(x, (0, 1 - size[1] % 2, 0, 1 - size[0] % 2))  # odd sides: the stride-2 grids hold the centre, so quarter turns map them onto themselves
        d2 = self.down2(self.down1(x))
        y = self.down3(d2)
        for first, second in zip(self.bottleneck[::2], self.bottleneck[1::2]):
            y = y + second(first(y))
        y = self.up(torch.cat([_upsample(y, d2), d2], 1))  # f3 + f2 regular fields, in that order
        return _upsample(self.head(y), x)[..., : size[0], : size[1]]


def _upsample(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return F.interpolate(x, size=like.shape[-2:], mode="bilinear", align_corners=False)
