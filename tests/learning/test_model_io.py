"""Model files (aer.learning.model_io): a saved network loads back, and a wrong file is rejected with the fix."""

import pytest
import torch

from aer.config import ConfigError
from aer.geometry import ROI
from aer.learning.fcn import FCNConfig, PushFCN
from aer.learning.model_io import load_model, save_model


def test_a_saved_model_loads_back_with_its_architecture_and_weights(tmp_path):
    network = FCNConfig(width=8, groups=4)
    torch.manual_seed(0)
    net = PushFCN(network).eval()
    save_model(net, network, tmp_path / "model.pt")
    loaded = load_model(tmp_path)  # a run folder holds model.pt
    assert loaded.config == network and not loaded.training
    height, target = torch.rand(1, ROI, ROI) * 0.1, torch.zeros(1, ROI, ROI)
    with torch.no_grad():
        assert torch.equal(loaded(height, target), net(height, target))


def test_model_file_of_another_architecture_is_rejected_with_the_fix(tmp_path):
    net = PushFCN(FCNConfig(width=8, groups=4))
    torch.save({"network": {"directions": "channels", "width": 16, "groups": 8}, "state_dict": net.state_dict()}, tmp_path / "model.pt")
    with pytest.raises(ConfigError, match="does not match"):
        load_model(tmp_path / "model.pt")
    torch.save({"weights": 1}, tmp_path / "other.pt")
    with pytest.raises(ConfigError, match="not a model written by"):
        load_model(tmp_path / "other.pt")
    with pytest.raises(ConfigError, match="scripts/train.py"):
        load_model(tmp_path / "missing.pt")
