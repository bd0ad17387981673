"""Configuration: compose conf/ with Hydra (the CLI) or read the generated params.yaml (DVC stages).

Both give the same plain dict; stages validate their own section with `section()` and fail with one line naming
the key when a value is missing or of the wrong type (DVC's `-S` overrides are not type-checked).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

import yaml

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
