"""The config system: strict keys and types from YAML, presets merged in order, CLI overrides, range
checks naming the key and its file; every shipped preset loads with its dataclass."""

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


def test_later_presets_win_key_by_key_and_errors_name_the_file_that_set_the_key(tmp_path):
    base, over = tmp_path / "base.yaml", tmp_path / "over.yaml"
    base.write_text("name: base\nsize: [2, 3]\ninner:\n  rate: 2.0e-4\n  steps: 5\n")
    over.write_text("inner:\n  steps: 7\n")
    assert load_config(Outer, [base, over]) == Outer(name="base", size=(2, 3), inner=Inner(rate=2.0e-4, steps=7))
    assert load_config(Outer, [over, base]).inner.steps == 5
    over.write_text("inner:\n  steps: 0\n")
    with pytest.raises(ConfigError, match=rf"^{over}: key 'inner\.steps' must be positive"):
        load_config(Outer, [base, over])
    over.write_text("inner:\n  stpes: 3\n")
    with pytest.raises(ConfigError, match=rf"^{over}: unknown key 'inner\.stpes'"):
        load_config(Outer, [base, over])
    base.write_text("size: [1, two]\n")
    over.write_text("")  # an empty preset sets nothing
    with pytest.raises(ConfigError, match=rf"^{base}: key 'size\[1\]' must be an integer"):
        load_config(Outer, [base, over])
    with pytest.raises(ConfigError, match="nope.yaml does not exist"):
        load_config(Outer, [over, tmp_path / "nope.yaml"])


def test_cli_takes_several_presets_in_order(tmp_path):
    base, over = tmp_path / "base.yaml", tmp_path / "over.yaml"
    base.write_text("name: base\ninner:\n  steps: 5\n")
    over.write_text("inner:\n  rate: 0.5\n")
    config = parse_cli(Outer, ["--config", str(base), str(over), "--inner.steps", "6"])
    assert config == Outer(name="base", inner=Inner(rate=0.5, steps=6))


CONFIGS = Path(__file__).parents[1] / "configs"


def preset_class(path: Path) -> type:
    """The dataclass a preset in configs/ fills, from its name: train*, pretrain*, demo*, eval*, collect*."""
    from aer.evaluation.demo import DemoConfig
    from aer.evaluation.runner import EvalConfig
    from aer.learning.pretrain import PretrainConfig
    from aer.learning.train_config import TrainConfig
    from aer.pushdata.collect import CollectConfig

    prefixes = (("train", TrainConfig), ("pretrain", PretrainConfig), ("demo", DemoConfig), ("eval", EvalConfig),
                ("collect", CollectConfig))
    for prefix, cls in prefixes:
        if path.name.startswith(prefix):
            return cls
    names = ", ".join(f"{prefix}*" for prefix, _ in prefixes)
    raise AssertionError(f"{path.name}: no dataclass for this preset; name it {names} (tests/test_config.py:preset_class)")


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*")), ids=lambda p: p.name)
def test_every_shipped_preset_loads_with_its_dataclass(path):
    assert path.suffix == ".yaml", f"{path.name}: configs/ holds YAML presets only"
    cls = preset_class(path)
    assert isinstance(load_config(cls, path), cls)


def _differences(values: dict, defaults: dict) -> dict:
    """The keys of ``values`` (nested) whose value is not the default's."""
    out = {}
    for key, value in values.items():
        if isinstance(value, dict) and isinstance(defaults.get(key), dict):
            if nested := _differences(value, defaults[key]):
                out[key] = nested
        elif value != defaults.get(key):
            out[key] = value
    return out


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_preset_states_only_its_differences_from_the_defaults(path):
    import yaml

    from aer.config import to_dict

    cls = preset_class(path)
    written = yaml.safe_load(path.read_text()) or {}
    defaults = to_dict(cls())
    assert _differences(written, defaults) == written, f"{path.name} repeats defaults: {sorted(set(written) - set(_differences(written, defaults)))}"


@pytest.mark.parametrize("name", ["demo.yaml", "eval.yaml", "collect.yaml", "train.yaml", "pretrain.yaml"])
def test_the_demo_and_evaluation_presets_are_their_dataclass_defaults(name):
    path = CONFIGS / name
    assert load_config(preset_class(path), path) == preset_class(path)()


def test_the_task_and_suction_configs_load_strictly_and_show_in_help(tmp_path, capsys):
    from aer.evaluation.runner import EvalConfig

    preset = write(tmp_path, "episode:\n  estimate_grasp_pose: true\n  task:\n    asset_set: proxy\n    goal_yaw: null\n"
                             "    target_visibility_range: [0.01, 0.2]\n    suction:\n      max_slip_m: null\n      ideal: true\n")
    task = load_config(EvalConfig, preset).episode.task
    assert (task.asset_set, task.goal_yaw, task.target_visibility_range) == ("proxy", None, (0.01, 0.2))
    assert task.suction.ideal and task.suction.max_slip_m is None
    for bad, message in (("    asset_set: mesh\n", r"episode\.task\.asset_set' must be one of 'ycb', 'proxy'"),
                         ("    model_ids: cracker\n", r"episode\.task\.model_ids' must be a list"),
                         ("    suction:\n      max_seal_angle_deg: 95.0\n", r"episode\.task\.suction\.max_seal_angle_deg' must be in \(0, 90\]")):
        with pytest.raises(ConfigError, match=message):
            load_config(EvalConfig, write(tmp_path, "episode:\n  estimate_grasp_pose: true\n  task:\n" + bad))
    with pytest.raises(SystemExit):
        parse_cli(EvalConfig, ["--help"])
    shown = capsys.readouterr().out
    for flag in ("--episode.task.num-objects", "--episode.task.asset-set", "--episode.task.suction.hold-force-limit-n",
                 "--episode.pose-estimation.method", "--place.intermediate-clearance-m", "--episode.max-pushes"):
        assert flag in shown, flag


def test_out_of_range_values_of_the_training_preset_name_the_key(tmp_path):
    from aer.learning.train_config import TrainConfig

    preset = Path(__file__).parents[1] / "configs" / "train.yaml"
    with pytest.raises(ConfigError, match=r"key 'episode\.push\.length_m' must be in \(0, 0\.4\] m, got -0\.1"):
        load_config(TrainConfig, [preset, write(tmp_path, "episode:\n  push:\n    length_m: -0.1\n")])
    with pytest.raises(ConfigError, match=r"key 'network\.directions' must be one of 'rotate', 'channels', 'equivariant', 'crops', got 0"):
        load_config(TrainConfig, [preset, write(tmp_path, "network:\n  directions: 0\n")])
    with pytest.raises(ConfigError, match=r"key 'gamma' must be in \[0, 1\), got 1\.5"):
        load_config(TrainConfig, [preset, write(tmp_path, "gamma: 1.5\n")])
