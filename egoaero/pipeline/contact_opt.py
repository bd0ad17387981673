"""Stage `contact_opt`: adaptive contact optimization of the assembled demo (egoaero.contact.optimize).

Inputs: assemble/demo.npz + demo.json and the object mesh the header names (reconstruct_object/object.obj).
Outputs (egoaero.pipeline.outputs CONTACT_DEMO, CONTACT_DEMO_HEADER, CONTACT_REPORT): the optimized demo in the
assemble format (object poses, mesh path and every array but hand_vertices/hand_joints copied unchanged) and the
per-frame contact report. With contact.enabled=false (the paper's ablation), or when the demo has no frame with both
a hand and an object pose, no object mesh, or a hand model without contact regions, the demo is written unchanged
and the report has after == before; the stage record says why.
"""

from __future__ import annotations

import copy
from dataclasses import replace
from typing import Any

import numpy as np
import trimesh

from egoaero.config import build_section
from egoaero.contact.config import ContactConfig
from egoaero.contact.optimize import optimize_contacts
from egoaero.contact.regions import ContactRegions
from egoaero.demo.assemble import Demo
from egoaero.geometry.surface import SurfaceSamples
from egoaero.io import atomic_save_npz
from egoaero.io.demo import write_demo
from egoaero.pipeline import outputs
from egoaero.pipeline.assemble import load_assembled_demo
from egoaero.pipeline.stage import Stage, StageContext


def contact_config(params: dict[str, Any]) -> ContactConfig:
    """The `contact` section of params as a ContactConfig (every key required, types checked)."""
    return build_section(ContactConfig, params, "contact")


def _unchanged_report(demo: Demo) -> dict[str, np.ndarray]:
    """The report of a demo that could not be measured: NaN gaps, no grasp frames, after == before."""
    T = len(demo.hand_joints)
    nan5 = np.full((T, 5), np.nan)
    wrist = np.asarray(demo.hand_joints[:, 0], float)
    zeros3 = np.zeros((T, 3))
    return {"gaps_before": nan5, "gaps_after": nan5.copy(), "pad_median_before": nan5.copy(),
            "pad_median_after": nan5.copy(), "region_before": np.full((T, 3), np.nan),
            "region_after": np.full((T, 3), np.nan), "grasp": np.zeros(T, bool), "active": np.zeros(T, bool),
            "taper": np.zeros(T), "opposing_finger": np.zeros(T, np.int64), "penetration_before": np.full(T, np.nan),
            "penetration_after": np.full(T, np.nan), "wrist_before": wrist, "wrist_after": wrist.copy(),
            "translation_raw": zeros3, "translation": zeros3.copy(), "finger_offsets": np.zeros((T, 5, 3)),
            "pushback": zeros3.copy(), "finger_rollback": np.zeros((T, 5, 3))}


def _why_not(ctx: StageContext, demo: Demo, regions: ContactRegions) -> str | None:
    if not (demo.hand_valid & demo.object_valid).any():
        return "no frame has both a hand and an object pose"
    mesh = demo.header.get("object_mesh")
    if not mesh or not (ctx.run.root / mesh).is_file():
        return "the demo names no object mesh on disk"
    return regions.usable()


def _contact_opt(ctx: StageContext) -> dict[str, Any]:
    cfg = contact_config(ctx.params)
    demo = load_assembled_demo(ctx)
    regions = ContactRegions.from_labels(demo.hand_label, demo.hand_finger, demo.hand_chain_weight)
    why = _why_not(ctx, demo, regions)
    record: dict[str, Any] = {"frames": len(demo.hand_joints), "enabled": cfg.enabled}
    if why is not None:
        report, out = _unchanged_report(demo), demo
        record.update(skipped=why, active_frames=0)
        print(f"contact_opt: {why}; the demo is written unchanged")
    else:
        mesh = trimesh.load(ctx.run.root / demo.header["object_mesh"], force="mesh")
        surface = SurfaceSamples.from_mesh(mesh, cfg.surface_samples, np.random.default_rng(cfg.seed))
        # No semantic stage prior in the pipeline yet: the window comes from hand validity and distance.
        res = optimize_contacts(demo.hand_vertices, demo.hand_joints, demo.hand_valid, demo.object_poses,
                                demo.object_valid, regions, surface, cfg)
        report = res.report
        out = replace(demo, hand_vertices=res.hand_vertices, hand_joints=res.hand_joints) if cfg.enabled else demo
        act = res.active_frames
        record.update(active_frames=act, grasp_frames=int(report["grasp"].sum()),
                      optimize_ms_per_active_frame=round(1000 * res.optimize_seconds / max(act, 1), 3))
        if not cfg.enabled:
            record["skipped"] = "contact.enabled is false: the demo is written unchanged"
    header = copy.deepcopy(demo.header)
    header["contact_optimization"] = {
        "enabled": cfg.enabled, "applied": why is None and cfg.enabled, "skipped": record.get("skipped"),
        "active_frames": int(record["active_frames"]), "source": outputs.DEMO,
    }
    write_demo(ctx.output(outputs.CONTACT_DEMO), ctx.output(outputs.CONTACT_DEMO_HEADER), replace(out, header=header))
    atomic_save_npz(ctx.output(outputs.CONTACT_REPORT), **report)
    return record


CONTACT_OPT = Stage("contact_opt", _contact_opt)
