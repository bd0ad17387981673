"""Stage `reconstruct_object`: the object mesh without CAD, from track_object's keyframes and optimized poses
(egoaero.recon): M_coarse from the neural object field (or the TSDF baseline), the optional refinement by an
external mesh, and convex parts for simulation.

Inputs: the sequence (RGB-D, masks) and track_object's keyframes, poses and status. Outputs: egoaero.pipeline.outputs
OBJECT_COARSE_MESH, OBJECT_MESH, OBJECT_COLLISION_DIR, OBJECT_MESH_STATS.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from typing import Any

import numpy as np
import trimesh

from egoaero.config import ConfigError, build_section
from egoaero.io import Sequence, SequenceError, atomic_write_json
from egoaero.object.observation import HandSurface, ObservationConfig, observe
from egoaero.object.result import TrackStatus
from egoaero.pipeline import outputs
from egoaero.pipeline.stage import Stage, StageContext
from egoaero.pipeline.track_object import hand_surface, tracker_config
from egoaero.recon.neural_field import View
from egoaero.recon.reconstruct import ReconConfig, coarse_mesh, decompose, mesh_stats, refine


def recon_config(params: dict[str, Any]) -> ReconConfig:
    """The `recon` section of params as a ReconConfig (every key required, types checked)."""
    return build_section(ReconConfig, params, "recon")


def keyframe_views(seq: Sequence, frames: np.ndarray, poses: np.ndarray, cfg: ObservationConfig,
                   margin_px: int, hand: HandSurface | None = None) -> list[View]:
    """The keyframes' object regions, cut as the tracker cuts them (with stage hand's mesh `hand`, when given)
    but with `margin_px` around the object (the space a view can show empty ends at its crop), with their
    optimized object-to-camera poses. Object-mask pixels on the hand's surface (bled into a ragged mask) are
    occluders in the view: a surface there would bloat the field."""
    cfg = dataclasses.replace(cfg, margin_px=margin_px)
    views = []
    for i, pose in zip(frames, poses):
        obs = observe(int(i), seq.rgb(int(i)), seq.depth(int(i)), seq.K, seq.object_mask(int(i)),
                      seq.hand_mask(int(i)), cfg, None if hand is None else hand.at(int(i)))
        if obs.empty:
            continue
        bled = np.zeros_like(obs.object_mask) if obs.bled is None else obs.bled
        views.append(View(obs.depth, obs.K, np.asarray(pose, float), obs.object_mask & ~bled,
                          obs.hand_mask | bled, obs.gray))
    return views


def with_tracked_frames(ctx: StageContext, frames: np.ndarray, poses: np.ndarray, stride: int
                         ) -> tuple[np.ndarray, np.ndarray]:
    """The keyframes plus every stride-th frame the tracker observed (tracked or re-localised, not interpolated),
    with their (4,4) object-to-camera poses: the memory pool keeps few views, and the field's free space and
    visual hull need the views between them. stride 0: keyframes only."""
    if stride <= 0:
        return frames, poses
    status = np.load(ctx.run.root / outputs.OBJECT_STATUS)
    tracked = np.load(ctx.run.root / outputs.OBJECT_POSES)
    observed = np.isin(status, [s.value for s in TrackStatus if s.observed])
    known = set(frames.tolist())
    extra = [t for t in np.flatnonzero(observed)[::stride] if t not in known]
    order = np.argsort(np.concatenate([frames, extra]), kind="stable")
    return (np.concatenate([frames, extra]).astype(np.int64)[order],
            np.concatenate([poses, tracked[extra].reshape(-1, 4, 4)])[order])


def _oracle_mesh(ctx: StageContext, cfg: ReconConfig) -> trimesh.Trimesh:
    """gt/object_mesh.obj for recon.method=cad; it is in the frame of gt's object poses, so the poses must be the
    oracle's too (tracker.method=gt)."""
    if tracker_config(ctx.params).method != "gt":
        raise ConfigError("recon.method=cad (the oracle mesh) needs tracker.method=gt: the mesh is in the frame of "
                          "gt's object poses, not of a tracker's canonical frame")
    gt = Sequence.open(ctx.sequence).gt
    path = None if gt is None else gt.object_mesh
    if path is None:
        raise SequenceError(ctx.sequence / "gt" / "object_mesh.obj", "missing: recon.method=cad needs the object mesh")
    return trimesh.load(path, force="mesh")


def _reconstruct_object(ctx: StageContext) -> dict[str, Any]:
    cfg = recon_config(ctx.params)
    if cfg.method == "cad":
        return _write_meshes(ctx, cfg, _oracle_mesh(ctx, cfg), None, None, {"keyframes": 0}, {})
    tracker = tracker_config(ctx.params)
    path = ctx.need(outputs.OBJECT_KEYFRAMES)
    with np.load(path) as kf:
        frames, poses = kf["frames"], kf["poses"]
    if len(frames) == 0:
        # The object was never tracked (e.g. never seen large enough to start): there is nothing to reconstruct.
        # Said in the stats and on stderr; no mesh is written, so nothing downstream mistakes a guess for one.
        print(f"reconstruct_object: {path}: the tracker kept no keyframe, no mesh written", file=sys.stderr)
        stats: dict[str, Any] = {"method": cfg.method, "keyframes": 0, "mesh": None,
                                 "reason": "the tracker kept no keyframe"}
        atomic_write_json(ctx.output(outputs.OBJECT_MESH_STATS), stats)
        return stats
    frames, poses = with_tracked_frames(ctx, frames, poses, cfg.frame_stride)
    seq = Sequence.open(ctx.sequence)
    t0 = time.perf_counter()
    views = keyframe_views(seq, frames, poses, tracker.observation, cfg.view_margin_px,
                           hand_surface(ctx, seq, tracker))
    t1 = time.perf_counter()
    coarse, info = coarse_mesh(views, cfg)
    t2 = time.perf_counter()
    final, aligned = refine(coarse, cfg)
    info = {"keyframes": len(views), **info}
    return _write_meshes(ctx, cfg, final, coarse, aligned, info, {"views": round(t1 - t0, 3),
                         "coarse_mesh": round(t2 - t1, 3), "refine": round(time.perf_counter() - t2, 3)})


def _write_meshes(ctx: StageContext, cfg: ReconConfig, final: trimesh.Trimesh, coarse: trimesh.Trimesh | None,
                  aligned: Any, info: dict[str, Any], seconds: dict[str, float]) -> dict[str, Any]:
    """M_O, M_coarse (M_O itself when there is none), the coacd parts and the stats."""
    t0 = time.perf_counter()
    coarse = final if coarse is None else coarse
    parts = decompose(final, cfg.coacd)
    coarse.export(ctx.output(outputs.OBJECT_COARSE_MESH))
    final.export(ctx.output(outputs.OBJECT_MESH))
    collision = ctx.output(outputs.OBJECT_COLLISION_DIR)
    collision.mkdir()
    for k, part in enumerate(parts):
        part.export(collision / f"part_{k:03d}.obj")
    atomic_write_json(collision / "params.json", dataclasses.asdict(cfg.coacd))
    stats = {"method": cfg.method, "refine": cfg.refine, "coarse": mesh_stats(coarse), "final": mesh_stats(final),
             "convex_parts": len(parts), **info,
             "seconds": {**seconds, "decompose": round(time.perf_counter() - t0, 3)}}
    if aligned is not None:
        stats["alignment"] = {"scale": aligned.transform.scale, "trimmed_mm": aligned.trimmed_mm}
    atomic_write_json(ctx.output(outputs.OBJECT_MESH_STATS), stats)
    return stats


RECONSTRUCT_OBJECT = Stage("reconstruct_object", _reconstruct_object)
