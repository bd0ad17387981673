"""Stage `track_object`: the object's 6-DoF trajectory without a CAD model (egoaero.object.tracker).

Inputs: RGB-D and the object and hand masks (the given masks until a segmentation stage exists), the camera
trajectory and table plane of stage ego_motion, and the depth-corrected hand of stage hand (the palm's motion
prior; its mesh tells hand points bled into the object mask).
Outputs (egoaero.pipeline.outputs): poses, validity and status per frame, diagnostics, the keyframe memory pool
and the fused object field and cloud for the reconstruction stage.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from egoaero.cli_support import progress_printer
from egoaero.config import build_section
from egoaero.io import Sequence, SequenceError, atomic_save_npy, atomic_save_npz, iter_frames
from egoaero.object.hand_prior import HandMotionPrior
from egoaero.object.observation import HandSurface, observe
from egoaero.object.result import REASONS, FrameResult, TrackStatus
from egoaero.object.gaps import fill_gaps
from egoaero.object.tracker import MemoryPoolTracker, TrackerConfig, make_tracker
from egoaero.pipeline import outputs
from egoaero.pipeline.ego_motion import table_plane
from egoaero.pipeline.hand import corrected_hand
from egoaero.pipeline.stage import Stage, StageContext


def tracker_config(params: dict[str, Any]) -> TrackerConfig:
    """The `tracker` section of params as a TrackerConfig (every key required, types checked)."""
    return build_section(TrackerConfig, params, "tracker")


@dataclass
class TrackingOutput:
    """A tracked sequence.

    Attributes:
        poses: (T,4,4) object(canonical)-to-camera, metres; NaN for frames without a pose.
        status: (T,) int8 TrackStatus.
        residual_mm, inlier_ratio, confidence: (T,) float per-frame diagnostics.
        matches: (T,) int feature correspondences behind each coarse pose.
        reason: (T,) int8 index into egoaero.object.result.REASONS of why a frame has no pose (-1: it has one).
        keyframes: frames (P,), poses (P,4,4), quality (P,) of the memory pool (empty for the baselines).
        field: the TSDF arrays (TSDFVolume.to_arrays) or None; cloud: points, normals (N,3) canonical frame.
        seconds: wall seconds per part of the work (read, observe, and the tracker's own parts).
    """

    poses: np.ndarray
    status: np.ndarray
    residual_mm: np.ndarray
    inlier_ratio: np.ndarray
    confidence: np.ndarray
    matches: np.ndarray
    reason: np.ndarray
    keyframes: dict[str, np.ndarray]
    field: dict[str, np.ndarray] | None
    cloud: dict[str, np.ndarray] | None
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def valid(self) -> np.ndarray:
        return np.isin(self.status, [s.value for s in TrackStatus if s.has_pose])


def _require_masks(seq: Sequence) -> None:
    if not seq.has_masks("object"):
        raise SequenceError(seq.path / "masks" / "object",
                            "track_object needs object masks (masks/object/<stem>.png) until a segment stage exists")


def _camera_poses(ctx: StageContext, seq: Sequence) -> np.ndarray:
    """(T,4,4) camera-to-world poses of stage ego_motion, checked against the sequence."""
    path = ctx.need(outputs.CAMERA_POSES, instead="or set tracker.ego_motion=false")
    camera = np.load(path)
    if camera.shape != (seq.num_frames, 4, 4):
        raise SequenceError(path, f"expected ({seq.num_frames}, 4, 4) camera-to-world poses, got {camera.shape}")
    return camera


def _hand_prior(ctx: StageContext, seq: Sequence, cfg: TrackerConfig) -> HandMotionPrior | None:
    """The palm's motion from stage hand's depth-corrected joints. Not the estimator's own joints: their depth
    errs by centimetres from frame to frame, which the RGB-D correction removes (over 10-frame carries on the
    synthetic hard sets, the palm lands the object 8-13 mm from where it went instead of 12-35 mm). Frames the
    hand stage only interpolated across an estimator gap are no evidence of the palm's motion."""
    if not cfg.hand_prior.enabled:
        return None
    joints, valid, interpolated = corrected_hand(ctx, seq.num_frames, "or set tracker.hand_prior.enabled=false")
    return HandMotionPrior(joints, valid & ~interpolated, cfg.hand_prior)


def hand_surface(ctx: StageContext, seq: Sequence, cfg: TrackerConfig) -> HandSurface | None:
    """Stage hand's corrected mesh for observe()'s hand pixels (None with tracker.observation.hand_surface_mm 0);
    track_object's frames and reconstruct_object's keyframe views are cut with it. Frames the hand stage only
    interpolated are left to the masks."""
    if cfg.observation.hand_surface_mm <= 0:
        return None
    instead = "or set tracker.observation.hand_surface_mm=0"
    _, valid, interpolated = corrected_hand(ctx, seq.num_frames, instead)
    path = ctx.need(outputs.HAND_VERTICES, instead)
    vertices = np.load(path, mmap_mode="r")
    if vertices.ndim != 3 or vertices.shape[0] != seq.num_frames or vertices.shape[2] != 3:
        raise SequenceError(path, f"expected ({seq.num_frames}, V, 3) hand vertices, got {vertices.shape}: "
                                  "rerun stage hand")
    return HandSurface(vertices, valid & ~interpolated)


def track_sequence(seq: Sequence, cfg: TrackerConfig, progress: Callable[[int, int], None] | None = None,
                   camera_poses: np.ndarray | None = None, table_normal: np.ndarray | None = None,
                   hand: HandMotionPrior | None = None, hand_surface: HandSurface | None = None) -> TrackingOutput:
    """Track the object through every frame of a sequence (needs masks/object; masks/hand is optional).

    camera_poses: (T,4,4) camera-to-world poses of stage ego_motion, metres: the motion prior then holds an object
    nobody moves still in the world rather than in the moving camera (None: a still head).
    table_normal: (3,) unit normal of stage ego_motion's table plane, world frame: re-localisation also tries turns
    about it (None: camera axes only).
    hand: the palm's motion prior (None: none; see _hand_prior).
    hand_surface: the hand's mesh, whose points bled into the object mask are the hand's (None: the masks only)."""
    _require_masks(seq)
    tracker = make_tracker(cfg, hand, camera_poses, table_normal)
    results: list[FrameResult] = []
    seconds = {"read": 0.0, "observe": 0.0, "track": 0.0}
    T = seq.num_frames
    t_read = time.perf_counter()
    for frame in iter_frames(seq):
        t0 = time.perf_counter()
        seconds["read"] += t0 - t_read
        obs = observe(frame.index, frame.rgb, frame.depth, seq.K, frame.object_mask, frame.hand_mask,
                      cfg.observation, None if hand_surface is None else hand_surface.at(frame.index))
        t1 = time.perf_counter()
        results.append(tracker.track(obs))
        t_read = time.perf_counter()
        seconds["observe"] += t1 - t0
        seconds["track"] += t_read - t1
        if progress is not None:
            progress(frame.index + 1, T)
    if cfg.fill_gaps:
        results = fill_gaps(results, cfg.max_gap, hand, camera_poses, cfg.gaps)
    poses = np.full((T, 4, 4), np.nan)
    for t, r in enumerate(results):
        if r.pose is not None:
            poses[t] = r.pose
    keyframes = {"frames": np.zeros(0, np.int64), "poses": np.zeros((0, 4, 4)), "quality": np.zeros(0)}
    field_arrays = cloud = None
    if isinstance(tracker, MemoryPoolTracker):
        kfs = tracker.pool.keyframes
        if kfs:
            keyframes = {"frames": np.array([k.frame for k in kfs]), "poses": np.stack([k.pose for k in kfs]),
                         "quality": np.array([k.quality for k in kfs])}
        if tracker.field is not None:
            field_arrays = tracker.field.to_arrays()
            points, normals = tracker.field.surface_points(50000)
            cloud = {"points": points, "normals": normals}
        seconds.update({f"track.{k}": v for k, v in tracker.timing.items()})
    return TrackingOutput(
        poses=poses, status=np.array([r.status.value for r in results], np.int8),
        residual_mm=np.array([r.residual_mm for r in results]), inlier_ratio=np.array([r.inlier_ratio for r in results]),
        confidence=np.array([r.confidence for r in results]), matches=np.array([r.matches for r in results]),
        reason=np.array([REASONS.index(r.reason) if r.reason else -1 for r in results], np.int8),
        keyframes=keyframes, field=field_arrays, cloud=cloud, seconds={k: round(v, 3) for k, v in seconds.items()})


def oracle_tracking(seq: Sequence, keyframes: int) -> TrackingOutput:
    """The oracle (tracker.method=gt, the "with object CAD" ablation): gt/object_poses for every frame, status
    TRACKED, and `keyframes` evenly spaced frames where the object is visible as the memory pool (for a
    reconstruction from oracle poses); no fused field."""
    gt = seq.gt
    poses = None if gt is None else gt.object_poses
    if poses is None:
        raise SequenceError(seq.path / "gt" / "object_poses.npy",
                            "missing: tracker.method=gt (the oracle object poses) needs it")
    T = seq.num_frames
    visible = np.ones(T, bool)
    if gt.path("object_visibility").exists():
        visible = np.asarray(gt.load("object_visibility"), float).reshape(T) > 0.5
    frames = np.flatnonzero(visible)
    frames = frames[np.linspace(0, len(frames) - 1, min(keyframes, len(frames))).astype(int)] if len(frames) else frames
    return TrackingOutput(
        poses=np.asarray(poses, float), status=np.full(T, TrackStatus.TRACKED.value, np.int8),
        residual_mm=np.zeros(T), inlier_ratio=np.ones(T), confidence=np.ones(T), matches=np.zeros(T, int),
        reason=np.full(T, -1, np.int8),
        keyframes={"frames": frames.astype(np.int64), "poses": np.asarray(poses, float)[frames],
                   "quality": np.ones(len(frames))}, field=None, cloud=None)


def _track_object(ctx: StageContext) -> dict[str, Any]:
    cfg = tracker_config(ctx.params)
    seq = Sequence.open(ctx.sequence)
    if cfg.method == "gt":
        out = oracle_tracking(seq, cfg.memory_pool.max_keyframes)
    else:
        _require_masks(seq)
        camera = _camera_poses(ctx, seq) if cfg.ego_motion else None
        plane = table_plane(ctx) if camera is not None else None
        out = track_sequence(seq, cfg, progress_printer("track_object"), camera,
                             None if plane is None else plane.normal, _hand_prior(ctx, seq, cfg),
                             hand_surface(ctx, seq, cfg))
    atomic_save_npy(ctx.output(outputs.OBJECT_POSES), out.poses)
    atomic_save_npy(ctx.output(outputs.OBJECT_VALID), out.valid)
    atomic_save_npy(ctx.output(outputs.OBJECT_STATUS), out.status)
    atomic_save_npz(ctx.output(outputs.OBJECT_TRACK_REPORT), residual_mm=out.residual_mm,
                    inlier_ratio=out.inlier_ratio, confidence=out.confidence, matches=out.matches,
                    reason=out.reason)
    atomic_save_npz(ctx.output(outputs.OBJECT_KEYFRAMES), **out.keyframes)
    if out.field is not None:
        atomic_save_npz(ctx.output(outputs.OBJECT_FIELD), **out.field)
    if out.cloud is not None:
        atomic_save_npz(ctx.output(outputs.OBJECT_CLOUD), **out.cloud)
    counts = {s.name.lower(): int((out.status == s.value).sum()) for s in TrackStatus}
    return {"frames": seq.num_frames, "method": cfg.method, "status": counts, "keyframes": len(out.keyframes["frames"]),
            "seconds_by_part": out.seconds}


TRACK_OBJECT = Stage("track_object", _track_object)
