"""Severe object tracking failure per frame: what local hand corrections cannot explain away.

From the tracker's own status and diagnostics (track_object/status.npy, track_report.npz) when present, and from
the object trajectory itself (no pose, or a pose jump no hand could cause).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.geometry import so3
from egoaero.object.result import TrackStatus
from egoaero.quality.config import TrackingConfig
from egoaero.timeline import runs
from egoaero.quality.window import object_centroids


@dataclass(frozen=True)
class TrackEvidence:
    """The tracker's per-frame outputs (T frames): status (T,) int8 TrackStatus; residual_mm (T,) float (NaN
    without a residual); inlier_ratio (T,) float 0-1. Any may be None when the run has no tracker report."""

    status: np.ndarray | None = None
    residual_mm: np.ndarray | None = None
    inlier_ratio: np.ndarray | None = None


def pose_jumps(object_poses: np.ndarray, object_valid: np.ndarray, centroid: np.ndarray, fps: float,
               cfg: TrackingConfig) -> np.ndarray:
    """(T,) bool: the frame's pose is reached from the previous valid pose faster than cfg.max_speed (centroid)
    or cfg.max_angular_speed allow; both ends of a jump are marked."""
    T = len(object_poses)
    out = np.zeros(T, bool)
    valid = np.flatnonzero(object_valid)
    c = object_centroids(object_poses, centroid)
    for a, b in zip(valid[:-1], valid[1:]):
        dt = (b - a) / fps
        speed = np.linalg.norm(c[b] - c[a]) / dt
        ang = np.rad2deg(float(so3.geodesic_distance(object_poses[a, :3, :3], object_poses[b, :3, :3]))) / dt
        if speed > cfg.max_speed or ang > cfg.max_angular_speed:
            out[a] = out[b] = True
    return out


def tracking_failures(object_poses: np.ndarray, object_valid: np.ndarray, centroid: np.ndarray, fps: float,
                      evidence: TrackEvidence, cfg: TrackingConfig) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Per-frame severe tracking failure.

    Args:
        object_poses: (T,4,4) object-to-table; object_valid: (T,) bool; centroid (3,) object frame, metres.

    Returns:
        failed (T,) bool, and its causes, each (T,) bool: no_pose, lost (status LOST/REJECTED), high_residual,
        low_inliers, long_interpolation, pose_jump.
    """
    T = len(object_poses)
    causes = {"no_pose": ~object_valid.astype(bool), "pose_jump": pose_jumps(object_poses, object_valid, centroid,
                                                                              fps, cfg)}
    zeros = np.zeros(T, bool)
    status = evidence.status
    if status is not None and len(status) == T:
        status = np.asarray(status, int)
        causes["lost"] = np.isin(status, [int(TrackStatus.LOST), int(TrackStatus.REJECTED)])
        interp = status == int(TrackStatus.INTERPOLATED)
        long_run = zeros.copy()
        for start, stop in runs(interp):
            if stop - start > cfg.max_interpolated_frames:
                long_run[start:stop] = True
        causes["long_interpolation"] = long_run
        observed = np.isin(status, [int(TrackStatus.INITIALIZED), int(TrackStatus.TRACKED),
                                    int(TrackStatus.RELOCALIZED)])
    else:
        causes["lost"], causes["long_interpolation"] = zeros.copy(), zeros.copy()
        observed = object_valid.astype(bool)
    if evidence.residual_mm is not None and len(evidence.residual_mm) == T:
        r = np.nan_to_num(np.asarray(evidence.residual_mm, float), nan=0.0)
        causes["high_residual"] = observed & (r > cfg.max_residual_mm)
    else:
        causes["high_residual"] = zeros.copy()
    if evidence.inlier_ratio is not None and len(evidence.inlier_ratio) == T:
        q = np.nan_to_num(np.asarray(evidence.inlier_ratio, float), nan=1.0)
        causes["low_inliers"] = observed & (q < cfg.min_inlier_ratio)
    else:
        causes["low_inliers"] = zeros.copy()
    failed = np.zeros(T, bool)
    for mask in causes.values():
        failed |= mask
    return failed, causes
