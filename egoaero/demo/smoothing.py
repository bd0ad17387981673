"""Light temporal smoothing of the demo: a centred window over valid frames, nothing that changes what the
trajectory does (no projection onto the table, no flattening of rotations)."""

from __future__ import annotations

import numpy as np

from egoaero.geometry.so3 import project_to_so3


def _windowed(values: np.ndarray, valid: np.ndarray, window: int, reduce) -> np.ndarray:
    """values (T,...) with each valid frame replaced by reduce(values of the valid frames within +-window//2)."""
    out = np.array(values, float, copy=True)
    if window <= 1:
        return out
    idx = np.flatnonzero(valid)
    for t in idx:
        out[t] = reduce(values[idx[np.abs(idx - t) <= window // 2]])
    return out


def smooth_translations(x: np.ndarray, valid: np.ndarray, window: int) -> np.ndarray:
    """(T,3) positions averaged over a centred window of `window` frames (odd; 1 = off) among the valid ones.
    Invalid frames are returned unchanged."""
    return _windowed(x, valid, window, lambda w: w.mean(axis=0))


def _mean_pose(poses: np.ndarray) -> np.ndarray:
    mean = np.eye(4)
    mean[:3, 3] = poses[:, :3, 3].mean(axis=0)
    mean[:3, :3] = project_to_so3(poses[:, :3, :3].mean(axis=0))
    return mean


def smooth_poses(poses: np.ndarray, valid: np.ndarray, window: int) -> np.ndarray:
    """(T,4,4) rigid poses smoothed over a centred window: translations averaged, rotations by the chordal mean
    (the rotation nearest the window's mean matrix), which for the few-degree jitter of tracking is the
    geodesic mean to first order."""
    return _windowed(poses, valid, window, _mean_pose)
