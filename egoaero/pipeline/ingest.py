"""Stage `ingest`: validate a recording and normalise it into the run layout.

Frames are not copied (a 300-frame recording is hundreds of MB): the run holds a manifest that pins what was
validated — the stems, intrinsics, metric depth scale, which optional inputs exist — and downstream stages read
frames through `egoaero.io.Sequence`. DVC tracks the recording itself as this stage's dependency.
"""

from __future__ import annotations

from typing import Any

from egoaero.config import section
from egoaero.io import atomic_write_json, validate_sequence
from egoaero.pipeline.stage import Stage, StageContext

MANIFEST = "sequence.json"


def _ingest(ctx: StageContext) -> dict[str, Any]:
    cfg = section(ctx.params, "ingest", {"check_frames": bool})
    seq = validate_sequence(ctx.sequence, check_frames=cfg["check_frames"])
    est = seq.hand_estimates()
    manifest = {
        "format": seq.meta.format,
        "sequence": str(ctx.sequence),
        "frames": seq.num_frames,
        "stems": list(seq.stems),
        "image_size": list(seq.image_size),
        "K": seq.K.tolist(),
        "fps": seq.meta.fps,
        "depth_scale": seq.meta.depth_scale,
        "task": seq.meta.task,
        "hand": seq.meta.hand,
        "source": seq.meta.source,
        "masks": {kind: seq.has_masks(kind) for kind in ("object", "hand")},
        "hand_estimates": None if est is None else {"frames": int(est.num_frames), "valid": int(est.valid.sum()),
                                                    "vertices": est.vertices is not None},
        "ground_truth": None if seq.gt is None else sorted(seq.gt.names),
    }
    atomic_write_json(ctx.out / MANIFEST, manifest)
    return {"frames": seq.num_frames}


INGEST = Stage("ingest", _ingest)
