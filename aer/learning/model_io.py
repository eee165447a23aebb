"""Model files: the push FCN alone with its architecture (``model.pt``), what evaluation, the demo and
the studies load. The whole training state is :mod:`aer.learning.checkpoint`'s."""

from __future__ import annotations

from pathlib import Path

import torch

from aer.config import ConfigError, from_dict, to_dict
from aer.learning.fcn import FCNConfig, PushFCN


def save_model(net: PushFCN, network: FCNConfig, path: Path) -> None:
    """Write ``net``'s weights and ``network`` (its architecture) to ``path``, through a renamed temporary
    file so a reader never sees half a model (:func:`load_model` reads it)."""
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"network": to_dict(network), "state_dict": net.state_dict()}, tmp)
    tmp.replace(path)


def load_model(path: Path) -> PushFCN:
    """A :class:`PushFCN` from ``model.pt`` (or a training run's folder, which holds one), in eval mode.

    Raises :class:`ConfigError` naming the fix when the file is missing, is not a model file, or its
    weights do not fit its own architecture."""
    path = Path(path)
    if path.is_dir():
        path = path / "model.pt"
    if not path.is_file():
        raise ConfigError(f"no model file {path}: train one with scripts/train.py or use results/learned/model.pt")
    data = torch.load(path, weights_only=False)
    if not isinstance(data, dict) or "network" not in data or "state_dict" not in data:
        raise ConfigError(f"{path} is not a model written by aer.learning.model_io.save_model (keys 'network', 'state_dict')")
    net = PushFCN(from_dict(FCNConfig, data["network"], source=str(path)))
    try:
        net.load_state_dict(data["state_dict"])
    except RuntimeError as err:
        raise ConfigError(f"{path} does not match its own network config: {err}") from err
    return net.eval()
