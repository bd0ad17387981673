"""Configuration: compose conf/ with Hydra (the CLI) or read the generated params.yaml (DVC stages).

Both give the same plain dict; stages validate their own section with `section()` and fail with one line naming
the key when a value is missing or of the wrong type (DVC's `-S` overrides are not type-checked).
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from pathlib import Path
from typing import Any, Iterable, TypeVar

import yaml

T = TypeVar("T")

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


class ConfigError(ValueError):
    """A missing or invalid configuration value; str() is one line naming the key."""


def compose(overrides: Iterable[str] = (), conf_dir: Path = CONF_DIR) -> dict[str, Any]:
    """conf/config.yaml composed with Hydra overrides (`key=value`, `+new=value`), as a plain dict."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf import OmegaConf

    if not (conf_dir / "config.yaml").is_file():
        raise ConfigError(f"{conf_dir}/config.yaml: not found (run from an EgoAERO checkout)")
    try:
        with initialize_config_dir(config_dir=str(conf_dir), version_base=None):
            cfg = hydra_compose(config_name="config", overrides=list(overrides))
    except HydraException as err:
        raise ConfigError(f"configuration override: {str(err).splitlines()[0]}") from None
    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]


def load_params(path: Path = Path("params.yaml")) -> dict[str, Any]:
    """The composed configuration DVC stages read."""
    if not path.is_file():
        raise ConfigError(f"{path}: not found; run `make params` (or `dvc exp run`) to compose it from conf/")
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections")
    return data


def section(params: dict[str, Any], name: str, required: dict[str, type | tuple[type, ...]]) -> dict[str, Any]:
    """params[name], checked: every key in `required` present with the given type (ints accepted as floats)."""
    sec = params.get(name)
    if not isinstance(sec, dict):
        raise ConfigError(f"params: section '{name}' is missing or not a mapping")
    for key, kind in required.items():
        if key not in sec:
            raise ConfigError(f"params: {name}.{key} is missing")
        value = sec[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            continue
        if bool not in kinds and isinstance(value, bool):
            raise ConfigError(f"params: {name}.{key} must be {'/'.join(k.__name__ for k in kinds)}, got {value!r}")
        if not isinstance(value, kinds):
            raise ConfigError(f"params: {name}.{key} must be {'/'.join(k.__name__ for k in kinds)}, got {value!r}")
    return sec


def build_section(cls: type[T], params: dict[str, Any], name: str) -> T:
    """params[name] as a `cls` (see :func:`build`); a missing section is one ConfigError naming it."""
    if name not in params:
        raise ConfigError(f"params: section '{name}' is missing")
    return build(cls, params[name], name)


def build(cls: type[T], mapping: Any, where: str) -> T:
    """A (frozen, possibly nested) dataclass from a params section, strictly: every field must be given (conf/
    is where defaults live; the dataclass defaults serve library users), unknown keys are refused with the
    nearest known name, and values must have the default's type (ints accepted for floats)."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    if not isinstance(mapping, dict):
        raise ConfigError(f"params: {where} must be a mapping, got {mapping!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in mapping:
        if key not in fields:
            near = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise ConfigError(f"params: unknown key {where}.{key}{hint}")
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in mapping:
            raise ConfigError(f"params: {where}.{name} is missing")
        kind, value = hints[name], mapping[name]
        if dataclasses.is_dataclass(kind):
            values[name] = build(kind, value, f"{where}.{name}")
            continue
        if typing.get_origin(kind) is tuple:  # tuple[float, ...] / tuple[int, ...]: a YAML list of numbers
            item = typing.get_args(kind)[0]
            allowed = (int,) if item is int else (int, float)
            if not isinstance(value, (list, tuple)) or not all(
                    isinstance(v, allowed) and not isinstance(v, bool) for v in value):
                what = "integers" if item is int else "numbers"
                raise ConfigError(f"params: {where}.{name} must be a list of {what}, got {value!r}")
            values[name] = tuple(item(v) for v in value)
            continue
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        ok = isinstance(value, kind) and not (kind is not bool and isinstance(value, bool)) \
            if isinstance(kind, type) else True
        if not ok:
            raise ConfigError(f"params: {where}.{name} must be {kind.__name__}, got {value!r}")
        values[name] = value
    try:
        return cls(**values)
    except ValueError as err:
        raise ConfigError(f"params: {where}: {err}") from None
