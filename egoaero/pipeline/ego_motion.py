"""Stage `ego_motion`: the head-mounted camera's trajectory (egoaero.slam.ego_motion) and the table plane.

Inputs: RGB-D; masks/hand and masks/object when the sequence has them (the paper removes the hand and the
manipulated object so that the static background dominates). Nothing else: a depth-only recording runs.
Outputs (egoaero.pipeline.outputs CAMERA_*, TABLE_PLANE): camera-to-world poses (npy and TUM), the per-frame
pose source, and the table plane in the world frame.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from egoaero.cli_support import progress_printer
from egoaero.config import build_section
from egoaero.geometry.plane import Plane
from egoaero.geometry.se3 import transform_points
from egoaero.io import Sequence, SequenceError, atomic_save_npy, atomic_save_npz, iter_frames
from egoaero.io.tum import write_tum
from egoaero.pipeline import outputs
from egoaero.pipeline.stage import Stage, StageContext
from egoaero.slam.config import SlamConfig
from egoaero.slam.ego_motion import EgoMotion, PoseSource, bridge_gaps
from egoaero.slam.static_scene import scan
from egoaero.slam.table import fit_table


def slam_config(params: dict[str, Any]) -> SlamConfig:
    """The `slam` section of params as a SlamConfig (every key required, types checked)."""
    return build_section(SlamConfig, params, "slam")


def table_plane(ctx: StageContext) -> Plane | None:
    """The table plane this stage wrote for the run (world frame, metres); None where it found no table."""
    path = ctx.run.root / outputs.TABLE_PLANE
    if not path.is_file():
        return None
    with np.load(path) as npz:
        normal, offset = np.asarray(npz["normal"], float), float(npz["offset"])
    if normal.shape != (3,) or not np.isfinite(normal).all() or not np.isfinite(offset):
        raise SequenceError(path, f"expected a finite (3,) normal and offset, got normal of shape {normal.shape}")
    return Plane(normal / np.linalg.norm(normal), offset)


def estimate_ego_motion(seq: Sequence, cfg: SlamConfig, progress: Callable[[int, int], None] | None = None
                        ) -> dict[str, Any]:
    """Camera poses (T,4,4) camera-to-world, report arrays, the table plane (or None) and timing."""
    ego = EgoMotion(cfg, seq.K)
    T = seq.num_frames
    poses = np.zeros((T, 4, 4))
    source = np.zeros(T, np.int8)
    inliers = np.zeros(T, np.int64)
    points = np.zeros(T, np.int64)
    table_points: list[np.ndarray] = []
    object_centre: np.ndarray | None = None
    t0 = time.perf_counter()
    for frame in iter_frames(seq):
        r = ego.track(frame.rgb, frame.depth, frame.hand_mask, frame.object_mask)
        i = frame.index
        poses[i], source[i], inliers[i], points[i] = r.pose, r.source, r.inliers, r.points
        if i < cfg.table.frames and r.source != PoseSource.LOST:
            table_points.append(transform_points(r.pose, r.scan))
            if object_centre is None and frame.object_mask is not None:
                obj = scan(frame.depth, seq.K, frame.object_mask & (frame.depth > 0), 1)
                if len(obj):
                    object_centre = transform_points(r.pose, np.median(obj, axis=0)[None])[0]
        if progress is not None:
            progress(i + 1, T)
    seconds = time.perf_counter() - t0
    poses = bridge_gaps(poses, source, cfg.visual.bridge_icp_frames)
    plane = None
    if table_points:
        plane = fit_table(np.concatenate(table_points), cfg.table, poses[0][:3, 3], object_centre)
    return {"poses": poses, "source": source, "inliers": inliers, "points": points, "plane": plane,
            "seconds": seconds}


def _ego_motion(ctx: StageContext) -> dict[str, Any]:
    cfg = slam_config(ctx.params)
    seq = Sequence.open(ctx.sequence)
    out = estimate_ego_motion(seq, cfg, progress_printer("ego_motion"))
    atomic_save_npy(ctx.output(outputs.CAMERA_POSES), out["poses"])
    write_tum(ctx.output(outputs.CAMERA_TUM), np.arange(seq.num_frames) / seq.meta.fps, out["poses"])
    atomic_save_npz(ctx.output(outputs.CAMERA_REPORT), source=out["source"], inliers=out["inliers"],
                    points=out["points"])
    plane = out["plane"]
    if plane is not None:
        atomic_save_npz(ctx.output(outputs.TABLE_PLANE), normal=plane.normal, offset=np.float64(plane.offset))
    counts = {s.name.lower(): int((out["source"] == s.value).sum()) for s in PoseSource}
    return {"frames": seq.num_frames, "method": cfg.method, "source": counts, "table_plane": plane is not None}


EGO_MOTION = Stage("ego_motion", _ego_motion)
