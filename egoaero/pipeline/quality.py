"""Stage `quality`: online quality assessment by bounded recoverability (egoaero.quality) of the assembled demo.

Reads assemble/demo.npz (the raw reconstruction it assesses), the object mesh the demo header names, the tracker's
status and track report (track_object/), and -- only to report after-optimization gaps -- contact_opt/demo.npz
when it exists. Writes quality/quality.json (decision, score, terms, per-finger states, attribution),
quality/diagnostics.npz and the PNG report.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from egoaero.config import build_section
from egoaero.geometry.surface import SurfaceSamples
from egoaero.io import atomic_save_npz, atomic_write_json, atomic_write_png
from egoaero.io.demo import read_demo
from egoaero.pipeline import outputs
from egoaero.pipeline.assemble import load_assembled_demo
from egoaero.pipeline.stage import Stage, StageContext
from egoaero.quality.config import QualityConfig
from egoaero.quality.score import assess
from egoaero.quality.tracking import TrackEvidence

# contact_opt's demo (same format as assemble's); named here until outputs.py has it



def quality_config(params: dict[str, Any]) -> QualityConfig:
    return build_section(QualityConfig, params, "quality")


def _evidence(ctx: StageContext) -> TrackEvidence:
    status_path = ctx.run.root / outputs.OBJECT_STATUS
    report_path = ctx.run.root / outputs.OBJECT_TRACK_REPORT
    status = np.load(status_path) if status_path.is_file() else None
    residual = inliers = None
    if report_path.is_file():
        with np.load(report_path) as npz:
            residual = np.asarray(npz["residual_mm"], float) if "residual_mm" in npz.files else None
            inliers = np.asarray(npz["inlier_ratio"], float) if "inlier_ratio" in npz.files else None
    return TrackEvidence(status=status, residual_mm=residual, inlier_ratio=inliers)


def _quality(ctx: StageContext) -> dict[str, Any]:
    cfg = quality_config(ctx.params)
    demo = load_assembled_demo(ctx)
    mesh_rel = demo.header.get("object_mesh")
    if not mesh_rel or not (ctx.run.root / mesh_rel).is_file():
        # Not an input error: reconstruct_object ran and found nothing to mesh (the tracker kept no keyframe).
        # A demo without object geometry cannot be replayed or repaired, which is itself the assessment.
        why = "no object mesh: reconstruct_object wrote none, so the demo cannot be replayed"
        print(f"quality: {why}; decision recapture")
        atomic_write_json(ctx.output(outputs.QUALITY_REPORT), {
            "decision": "recapture", "score": 0.0, "primary_failure": "object_reconstruction",
            "attribution": ["object_reconstruction"], "notes": [why], "frames": int(len(demo.hand_vertices)),
            "inputs": {"demo": outputs.DEMO, "object_mesh": None, "contact_opt_demo": None}})
        return {"frames": int(len(demo.hand_vertices)), "decision": "recapture", "score": 0.0, "skipped": why}
    mesh = trimesh.load(ctx.run.root / mesh_rel, force="mesh", process=False)
    surface = SurfaceSamples.from_mesh(mesh, cfg.surface_samples, np.random.default_rng(cfg.seed))
    reference = None
    contact_path = ctx.run.root / outputs.CONTACT_DEMO
    if contact_path.is_file():
        optimized = read_demo(contact_path)
        if optimized.hand_vertices.shape == demo.hand_vertices.shape:
            reference = optimized.hand_vertices
    result = assess(demo, surface, np.asarray(mesh.centroid, float), _evidence(ctx), cfg, reference)
    report = result.summary()
    report["inputs"] = {"demo": outputs.DEMO, "object_mesh": mesh_rel,
                        "contact_opt_demo": outputs.CONTACT_DEMO if reference is not None else None}
    report["thresholds"] = {"accept_score": cfg.score.accept_score, "repair_score": cfg.score.repair_score,
                            "delta_max_m": cfg.projection.delta_max, "eps_gap_m": cfg.recoverability.eps_gap,
                            "eps_delta_m": cfg.recoverability.eps_delta}
    atomic_save_npz(ctx.output(outputs.QUALITY_DIAGNOSTICS), **result.arrays())
    if cfg.plots:
        from egoaero.quality.report import corrections_figure, gaps_figure, summary_figure

        atomic_write_png(ctx.output(outputs.QUALITY_GAPS_PLOT), gaps_figure(result, cfg))
        atomic_write_png(ctx.output(outputs.QUALITY_CORRECTIONS_PLOT), corrections_figure(result, cfg))
        atomic_write_png(ctx.output(outputs.QUALITY_SUMMARY_PLOT), summary_figure(result, cfg))
        report["plots"] = [outputs.QUALITY_GAPS_PLOT, outputs.QUALITY_CORRECTIONS_PLOT, outputs.QUALITY_SUMMARY_PLOT]
    atomic_write_json(ctx.output(outputs.QUALITY_REPORT), report)
    return {"frames": int(len(demo.hand_vertices)), "decision": result.decision, "score": round(result.score, 6)}


QUALITY = Stage("quality", _quality)
