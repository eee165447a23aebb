"""The VPG-style baseline of the decision-time benchmark: a DenseNet-121 FCN over 16 rotated copies of
the ROI, as VPG (Zeng et al. 2018) scores pushes. Needs torchvision, an optional extra
(``pip install -e .[benchmark]``); without it the benchmark leaves the baseline's rows out."""

from __future__ import annotations

import importlib.util

import numpy as np

MISSING_TORCHVISION = "skipped: torchvision is not installed (pip install -e .[benchmark])"
"""The report's note when the baseline cannot be built."""


def torchvision_available() -> bool:
    """Whether torchvision (the DenseNet-121 trunk) can be imported."""
    return importlib.util.find_spec("torchvision") is not None


class VPGDenseNetFCN:
    """The VPG-style baseline for the decision-time ratio: DenseNet-121 features (random init, torchvision)
    over 16 rotated copies of the ROI (height replicated to 3 channels; padded to the diagonal, as VPG
    pads, through the same :func:`aer.learning.fcn.turned_pass` as ours), a 1x1 head, upsampled back."""

    def __init__(self):
        import torch
        from torchvision.models import densenet121

        self.trunk = densenet121(weights=None).features.eval()
        self.head = torch.nn.Conv2d(1024, 1, 1).eval()

    def __call__(self, height, target_mask):
        import torch
        from torch.nn import functional as F

        from aer.geometry import NUM_DIRECTIONS
        from aer.learning.fcn import turned_pass

        angles = -torch.arange(NUM_DIRECTIONS, dtype=torch.float32) * (2 * np.pi / NUM_DIRECTIONS)
        x = torch.cat([height, height, target_mask], 1).repeat(NUM_DIRECTIONS, 1, 1, 1)
        scores = lambda z: F.interpolate(self.head(self.trunk(z)), size=z.shape[-2:], mode="bilinear", align_corners=False)  # noqa: E731
        return turned_pass(scores, x, angles).reshape(1, -1)
