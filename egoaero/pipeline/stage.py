"""The stage abstraction: one implementation per stage, called by DVC's stages/*.py and by `egoaero run`."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from egoaero.io import RunLayout, atomic_write_json


@dataclass(frozen=True)
class StageContext:
    """What a stage gets: the sequence directory, the run directory and the composed configuration."""

    sequence: Path
    run: RunLayout
    params: dict[str, Any]


# A stage body returns its record: at least {"frames": int} for per-frame stages, plus anything worth keeping.
StageBody = Callable[[StageContext], dict[str, Any]]


@dataclass(frozen=True)
class Stage:
    name: str
    body: StageBody
    per_frame: bool = True

    def __call__(self, ctx: StageContext) -> dict[str, Any]:
        """Run the stage and write its record (wall seconds, frames/s) atomically to <run>/<name>/stage.json."""
        ctx.run.stage_dir(self.name).mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        record = dict(self.body(ctx))
        seconds = time.perf_counter() - t0
        record["seconds"] = round(seconds, 4)
        if self.per_frame and record.get("frames"):
            record["fps"] = round(record["frames"] / max(seconds, 1e-9), 3)
        atomic_write_json(ctx.run.stage_record_path(self.name), record)
        return record
