"""The pipeline: the ordered stages after `ingest`, run for one sequence by DVC (stages/*.py) or `egoaero run`.

Later stages (segment, hand, ego_motion, track_object, ...) register here in DAG order.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from egoaero.io import RunLayout
from egoaero.pipeline.assemble import ASSEMBLE
from egoaero.pipeline.build_task import BUILD_TASK
from egoaero.pipeline.contact_opt import CONTACT_OPT
from egoaero.pipeline.ego_motion import EGO_MOTION
from egoaero.pipeline.evaluate import EVALUATE
from egoaero.pipeline.hand import HAND
from egoaero.pipeline.ingest import INGEST
from egoaero.pipeline.quality import QUALITY
from egoaero.pipeline.retarget import RETARGET
from egoaero.pipeline.stage import Stage, StageContext
from egoaero.pipeline.reconstruct_object import RECONSTRUCT_OBJECT
from egoaero.pipeline.track_object import TRACK_OBJECT
from egoaero.pipeline.train_policy import TRAIN_RESIDUAL, TRAIN_TRACKING

STAGES: tuple[Stage, ...] = (INGEST, HAND, EGO_MOTION, TRACK_OBJECT, RECONSTRUCT_OBJECT, ASSEMBLE, CONTACT_OPT, QUALITY,
                             RETARGET, BUILD_TASK, TRAIN_TRACKING, TRAIN_RESIDUAL, EVALUATE)
STAGE_NAMES: tuple[str, ...] = tuple(s.name for s in STAGES)


def get_stage(name: str) -> Stage:
    for stage in STAGES:
        if stage.name == name:
            return stage
    raise KeyError(f"unknown stage '{name}'; stages: {', '.join(STAGE_NAMES)}")


def run_stage(name: str, sequence: Path, run: Path, params: dict[str, Any]) -> dict[str, Any]:
    """Run one stage on one sequence (what each DVC stage script does); returns its record."""
    return get_stage(name)(StageContext(sequence=Path(sequence), run=RunLayout(run), params=params))


def run_sequence(sequence: Path, run: Path, params: dict[str, Any], until: str | None = None,
                 log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """Run the stages in order up to and including `until` (all when None); returns their records."""
    last = STAGE_NAMES.index(get_stage(until).name) if until else len(STAGES) - 1
    ctx = StageContext(sequence=Path(sequence), run=RunLayout(run), params=params)
    records = []
    for stage in STAGES[: last + 1]:
        record = stage(ctx)
        log(f"{stage.name}: {record['seconds']:.2f} s" + (f", {record['fps']:.1f} frames/s" if "fps" in record else ""))
        records.append(record)
    return records
