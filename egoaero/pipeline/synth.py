"""Glue from the `synth` config section to the generator (used by the DVC stage and `egoaero synth`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from egoaero.config import ConfigError, section
from egoaero.synth.generate import SynthConfig, SynthPipeline, SynthReport


def synth_config(params: dict[str, Any], frames: int | None = None) -> SynthConfig:
    sec = dict(section(params, "synth", {"seed": int, "frames": int, "width": int, "height": int, "fps": float,
                                         "focal": float}))
    if frames is not None:
        sec["frames"] = frames
    try:
        return SynthConfig.from_mapping(sec)
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"params: synth: {err}") from None


def synth_named(params: dict[str, Any], name: str, out: Path,
                progress: Callable[[int, int], None] | None = None) -> SynthReport:
    """Generate the sequence `synth_sequences.<name>` of the configuration into `out`."""
    entries = params.get("synth_sequences") or {}
    if name not in entries:
        raise ConfigError(f"params: synth_sequences.{name} is missing (known: {', '.join(entries) or 'none'})")
    entry = section({"entry": entries[name]}, "entry", {"object": str, "motion": str, "hard": bool,
                                                        "seed_offset": int})
    cfg = synth_config(params)
    seed = int(params["synth"]["seed"]) + entry["seed_offset"]
    return SynthPipeline(cfg, seed=seed, motion=entry["motion"], hard=entry["hard"],
                         object_name=entry["object"]).run(out, progress=progress, overwrite=True)
