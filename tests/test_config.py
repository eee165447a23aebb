"""The config system: strict keys and types from YAML, CLI overrides, range checks naming the key."""

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from aer.config import ConfigError, check, dump_config, load_config, parse_cli


@dataclass(frozen=True)
class Inner:
    rate: float = 1.0e-3
    """Learning rate."""
    steps: int = 10
    """Steps."""

    def __post_init__(self):
        check(self.steps > 0, "steps", f"must be positive, got {self.steps}")


@dataclass(frozen=True)
class Outer:
    name: str = "run"
    """Run name."""
    size: tuple[int, int] = (4, 4)
    """Grid size."""
    inner: Inner = field(default_factory=Inner)
    """Nested section."""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "preset.yaml"
    path.write_text(text)
    return path


def test_yaml_values_override_defaults(tmp_path):
    config = load_config(Outer, write(tmp_path, "name: a\nsize: [2, 3]\ninner:\n  rate: 2.0e-4\n"))
    assert config == Outer(name="a", size=(2, 3), inner=Inner(rate=2.0e-4, steps=10))


def test_misspelt_key_is_rejected_with_its_name(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown key 'inner\.stpes'.*valid keys here are: rate, steps"):
        load_config(Outer, write(tmp_path, "inner:\n  stpes: 3\n"))


def test_string_where_a_number_belongs_is_rejected_with_the_key(tmp_path):
    with pytest.raises(ConfigError, match=r"key 'inner\.rate' must be a number, got '1e-4'.*1\.0e-4"):
        load_config(Outer, write(tmp_path, "inner:\n  rate: 1e-4\n"))
    with pytest.raises(ConfigError, match=r"key 'inner\.steps' must be an integer, got 'ten'"):
        load_config(Outer, write(tmp_path, "inner:\n  steps: ten\n"))


def test_out_of_range_value_names_the_full_key(tmp_path):
    with pytest.raises(ConfigError, match=r"key 'inner\.steps' must be positive, got 0"):
        load_config(Outer, write(tmp_path, "inner:\n  steps: 0\n"))


def test_wrong_list_length_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"key 'size' must be a list of 2 items"):
        load_config(Outer, write(tmp_path, "size: [1, 2, 3]\n"))
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(Outer, tmp_path / "nope.yaml")


def test_cli_overrides_preset_and_dump_round_trips(tmp_path):
    preset = write(tmp_path, "name: from-yaml\ninner:\n  steps: 5\n")
    config = parse_cli(Outer, ["--config", str(preset), "--inner.steps", "7"])
    assert (config.name, config.inner.steps) == ("from-yaml", 7)
    dump_config(config, tmp_path / "resolved.yaml")
    assert load_config(Outer, tmp_path / "resolved.yaml") == config
    with pytest.raises(SystemExit):
        parse_cli(Outer, ["--inner.steps", "0"])


def test_shipped_presets_load():
    from aer.evaluation.demo import DemoConfig

    assert load_config(DemoConfig, Path(__file__).parents[1] / "configs" / "demo.yaml") == DemoConfig()


def test_out_of_range_values_of_the_training_preset_name_the_key(tmp_path):
    from aer.learning.train import TrainConfig

    preset = Path(__file__).parents[1] / "configs" / "train.yaml"
    text = preset.read_text()
    with pytest.raises(ConfigError, match=r"key 'episode\.perception\.action_mask\.push\.length_m' must be in \(0, 0\.4\] m, got -0\.1"):
        load_config(TrainConfig, write(tmp_path, text + "episode:\n  perception:\n    action_mask:\n      push:\n        length_m: -0.1\n"))
    with pytest.raises(ConfigError, match=r"key 'network\.directions' must be one of 'rotate', 'channels', got 0"):
        load_config(TrainConfig, write(tmp_path, text.replace("directions: channels", "directions: 0")))
    with pytest.raises(ConfigError, match=r"key 'gamma' must be in \[0, 1\), got 1\.5"):
        load_config(TrainConfig, write(tmp_path, text.replace("gamma: 0.5", "gamma: 1.5")))
