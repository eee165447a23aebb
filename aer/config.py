"""Configuration: frozen dataclasses filled strictly from YAML presets, then from the command line.

This module owns the rules every config in the project follows:

- a config is a frozen dataclass whose fields carry a docstring (tyro shows it as ``--help``);
- a YAML preset may set any subset of the fields; an unknown key or a value of the wrong type is a
  :class:`ConfigError` that names the key (``episode.task.num_objects``) and the file that set it;
- presets state differences: ``--config base.yaml more.yaml`` deep-merges the files in order over the
  config's defaults (a later file's value wins, key by key, down to the leaves), so a section a file sets
  keeps every default it does not name, the parent's included (EvalConfig's episode estimates the grasp
  pose whether or not a preset sets ``episode.max_pushes``);
- command-line flags (tyro) override the presets: ``--config configs/demo.yaml --seed 3``;
- range checks live in each dataclass's ``__post_init__`` and raise :class:`ConfigError` too.

Write floats in YAML as ``1.0e-4``: PyYAML reads ``1e-4`` as a string, which is rejected here.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml

from aer_tasks.config_checks import ConfigError, OutOfRange, check

__all__ = ["ConfigError", "check", "dump_config", "from_dict", "load_config", "parse_cli", "to_dict"]

T = TypeVar("T")


def load_config(
    cls: type[T], paths: str | Path | Sequence[str | Path] | None = None, overrides: dict[str, Any] | None = None
) -> T:
    """Build ``cls`` from its defaults, then the YAML files ``paths`` deep-merged over them in order (later
    files win, key by key, down to the leaves), then a nested ``overrides`` mapping.

    Raises :class:`ConfigError` naming the offending key and the file that set it.
    """
    files = [paths] if isinstance(paths, (str, Path)) else list(paths or [])
    data: dict[str, Any] = {}
    origins: dict[str, str] = {}
    for path in files:
        loaded = _read_yaml(Path(path))
        data = _merge(data, loaded)
        origins.update(dict.fromkeys(_leaf_keys(loaded), str(path)))
    source = " + ".join(str(p) for p in files) or "defaults"
    # A preset states differences: a section it sets starts from the parent's default (EvalConfig's episode
    # estimates the grasp pose, TrainConfig's skips solved scenes), not from the section class's defaults.
    config = from_dict(cls, _merge(to_dict(cls()), data), source=source, origins=origins)
    if overrides:
        config = from_dict(cls, _merge(to_dict(config), overrides), source="overrides")
    return config


def _read_yaml(path: Path) -> dict[str, Any]:
    """The mapping in the YAML file ``path`` ({} for an empty file)."""
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist (presets are in configs/)")
    try:
        loaded = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError(f"config file {path} is not valid YAML: {err}") from err
    if loaded is not None and not isinstance(loaded, dict):
        raise ConfigError(f"config file {path} must hold a mapping of keys to values, got {type(loaded).__name__}")
    return loaded or {}


def _leaf_keys(data: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted paths of the values in a nested mapping that are not themselves mappings."""
    keys = []
    for key, value in data.items():
        if isinstance(value, dict) and value:
            keys += _leaf_keys(value, f"{prefix}{key}.")
        else:
            keys.append(prefix + str(key))
    return keys


def from_dict(
    cls: type[T], data: dict[str, Any], *, source: str = "config", prefix: str = "", origins: Mapping[str, str] | None = None
) -> T:
    """Strictly convert a nested mapping into the dataclass ``cls`` (missing keys keep their defaults).

    Errors name ``source``, or the file ``origins`` gives for the key (dotted path -> file that set it).
    """
    if not isinstance(data, dict):
        where = _origin(source, origins, prefix.rstrip("."))
        raise ConfigError(f"{where}: '{prefix.rstrip('.') or '<root>'}' must be a mapping, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        key = prefix + unknown[0]
        raise ConfigError(
            f"{_origin(source, origins, key)}: unknown key '{key}'; valid keys here are: {', '.join(sorted(fields))}"
        )
    hints = typing.get_type_hints(cls)
    kwargs = {
        name: _convert(hints[name], value, key=prefix + name, source=source, origins=origins) for name, value in data.items()
    }
    try:
        return cls(**kwargs)
    except OutOfRange as err:
        raise ConfigError(f"{_origin(source, origins, prefix + err.key)}: key '{prefix}{err.key}' {err.reason}") from None


def to_dict(config: Any) -> dict[str, Any]:
    """Nested plain-Python mapping of a config dataclass (tuples become lists), ready for YAML."""

    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, (tuple, list)):
            return [plain(v) for v in value]
        if isinstance(value, Path):
            return str(value)
        return value

    return plain(config)


def dump_config(config: Any, path: str | Path) -> None:
    """Write the resolved config as YAML (readable back by :func:`load_config`)."""
    Path(path).write_text(yaml.safe_dump(to_dict(config), sort_keys=False))


def parse_cli(cls: type[T], args: list[str] | None = None, description: str | None = None) -> T:
    """Command-line entry: ``--config A.yaml [B.yaml ...]`` then tyro flags for every field.

    The presets (if given, deep-merged in order: see :func:`load_config`) replace the dataclass defaults;
    flags override the presets.
    """
    import tyro

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--config", type=Path, nargs="+", action="extend", default=[])
    known, rest = pre.parse_known_args(args)
    try:
        default = load_config(cls, known.config)
    except ConfigError as err:
        raise SystemExit(f"error: {err}") from None
    config = tyro.cli(cls, default=default, args=rest, description=description)
    # tyro builds the dataclass itself; re-run the strict path so range checks hold for flags too.
    try:
        return from_dict(cls, to_dict(config), source="command line")
    except ConfigError as err:
        raise SystemExit(f"error: {err}") from None


def _merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _origin(source: str, origins: Mapping[str, str] | None, key: str) -> str:
    """The file that set ``key`` (or the closest section above it) according to ``origins``; else ``source``."""
    key = re.sub(r"(\[\d+\])+$", "", key)
    while origins:
        if key in origins:
            return origins[key]
        if "." not in key:
            break
        key = re.sub(r"(\[\d+\])+$", "", key.rsplit(".", 1)[0])
    return source


def _convert(tp: Any, value: Any, *, key: str, source: str, origins: Mapping[str, str] | None = None) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert it (lists -> tuples, dicts -> dataclasses)."""
    where = _origin(source, origins, key)

    def wrong(expected: str) -> ConfigError:
        return ConfigError(f"{where}: key '{key}' must be {expected}, got {value!r} ({type(value).__name__})")

    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, source=source, prefix=key + ".", origins=origins)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(tp)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _convert(option, value, key=key, source=source, origins=origins)
            except ConfigError as err:
                errors.append(err)
        raise wrong(" or ".join(_type_name(o) for o in options))
    if origin is Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise wrong("one of " + ", ".join(repr(a) for a in allowed))
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise wrong(f"a list ({_type_name(tp)})")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, key=f"{key}[{i}]", source=source, origins=origins) for i, v in enumerate(value))
        if len(args) != len(value):
            raise wrong(f"a list of {len(args)} items")
        return tuple(_convert(a, v, key=f"{key}[{i}]", source=source, origins=origins) for i, (a, v) in enumerate(zip(args, value)))
    if tp is bool:
        if not isinstance(value, bool):
            raise wrong("true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong("an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            hint = " (write floats in YAML as 1.0e-4, not 1e-4)" if isinstance(value, str) else ""
            raise ConfigError(
                f"{where}: key '{key}' must be a number, got {value!r} ({type(value).__name__}){hint}"
            )
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise wrong("a string")
        return value
    if tp is Path:
        if not isinstance(value, (str, Path)):
            raise wrong("a path")
        return Path(value)
    if tp is Any:
        return value
    raise ConfigError(f"{where}: key '{key}' has an unsupported type {tp!r} in its dataclass")
