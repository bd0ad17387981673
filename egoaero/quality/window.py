"""The active manipulation window W (the frames whose contact matters): where the object moves, padded."""

from __future__ import annotations

import numpy as np

from egoaero.timeline import dilate, runs
from egoaero.geometry import so3
from egoaero.quality.config import WindowConfig


def object_centroids(object_poses: np.ndarray, centroid: np.ndarray) -> np.ndarray:
    """(T,3) the object's mesh centroid (3,) (object frame) in the table frame, NaN where a pose is NaN."""
    return np.einsum("tij,j->ti", object_poses[:, :3, :3], centroid) + object_poses[:, :3, 3]


def object_motion(object_poses: np.ndarray, object_valid: np.ndarray, centroid: np.ndarray, fps: float,
                  cfg: WindowConfig) -> np.ndarray:
    """(T,) bool: the object moves (centroid speed or angular speed above the thresholds, from valid poses
    cfg.span_frames apart on each side; runs shorter than cfg.min_motion_frames dropped).

    Args:
        object_poses: (T,4,4) object-to-table; object_valid: (T,) bool; centroid: (3,) object frame, metres.
    """
    T = len(object_poses)
    c = object_centroids(object_poses, centroid)
    moving = np.zeros(T, bool)
    k = cfg.span_frames
    for t in range(T):
        a, b = max(t - k, 0), min(t + k, T - 1)
        # nearest valid frames inside the span on each side
        left = [i for i in range(a, t + 1) if object_valid[i]]
        right = [i for i in range(t, b + 1) if object_valid[i]]
        if not left or not right or right[-1] == left[0]:
            continue
        i, j = left[0], right[-1]
        dt = (j - i) / fps
        speed = np.linalg.norm(c[j] - c[i]) / dt
        ang = np.rad2deg(float(so3.geodesic_distance(object_poses[i, :3, :3], object_poses[j, :3, :3]))) / dt
        moving[t] = speed > cfg.min_speed or ang > cfg.min_angular_speed
    for start, stop in runs(moving):
        if stop - start < cfg.min_motion_frames:
            moving[start:stop] = False
    return moving


def active_window(moving: np.ndarray, min_gap: np.ndarray, cfg: WindowConfig) -> np.ndarray:
    """(T,) bool W: the motion frames dilated by cfg.pad_frames; when the object never moves, the frames where some
    fingertip pad is within cfg.near_gap (min_gap (T,) metres, NaN without a hand)."""
    if moving.any():
        return dilate(moving, cfg.pad_frames)
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(min_gap, nan=np.inf) < cfg.near_gap
