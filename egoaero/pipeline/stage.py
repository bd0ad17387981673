"""The stage abstraction: one implementation per stage, called by DVC's stages/*.py and by `egoaero run`."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

from egoaero.io import RunLayout, SequenceError, atomic_directory, atomic_write_json


@dataclass(frozen=True)
class StageContext:
    """What a stage gets: the sequence directory, the run directory, the composed configuration and `out`, the
    folder its outputs go to (a temp sibling of run/<stage>/ that replaces it when the stage succeeds)."""

    sequence: Path
    run: RunLayout
    params: dict[str, Any]
    out: Path | None = None
    stage: str = ""  # the running stage's name (set by Stage)

    def output(self, relative: str) -> Path:
        """Where the running stage writes a run-relative output path such as outputs.OBJECT_POSES
        ("track_object/object_poses.npy" -> <out>/object_poses.npy)."""
        if self.out is None:
            raise RuntimeError("output paths exist only while a stage runs")
        return self.out.joinpath(*Path(relative).parts[1:])

    def need(self, relative: str, instead: str = "") -> Path:
        """An earlier stage's output, a run-relative path such as outputs.CAMERA_POSES whose first part names that
        stage; when it is missing, one SequenceError naming the file and the stage to run first (or `instead`, what
        else the user may do)."""
        path = self.run.root / relative
        if not path.exists():
            producer = Path(relative).parts[0]
            todo = f"run it first{', ' + instead if instead else ''}"
            raise SequenceError(path, f"missing: {self.stage or 'this stage'} needs the {producer} stage's output ({todo})")
        return path


# A stage body returns its record: at least {"frames": int} for per-frame stages, plus anything worth keeping.
StageBody = Callable[[StageContext], dict[str, Any]]


@dataclass(frozen=True)
class Stage:
    name: str
    body: StageBody
    per_frame: bool = True

    def __call__(self, ctx: StageContext) -> dict[str, Any]:
        """Run the stage into a temp folder, add its record (wall seconds, frames/s) as stage.json, then put the
        folder in place as <run>/<name>/: a killed or failed stage leaves the previous outputs untouched."""
        final = ctx.run.stage_dir(self.name)
        with atomic_directory(final) as out:
            t0 = time.perf_counter()
            record = dict(self.body(replace(ctx, out=out, stage=self.name)))
            seconds = time.perf_counter() - t0
            record["seconds"] = round(seconds, 4)
            if self.per_frame and record.get("frames"):
                record["fps"] = round(record["frames"] / max(seconds, 1e-9), 3)
            atomic_write_json(out / ctx.run.stage_record_path(self.name).name, record)
        return record
