"""Runs of frames in (T,) bool masks: the small timeline helpers the per-frame stages share (active windows,
padding, gaps between valid frames)."""

from __future__ import annotations

import numpy as np


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a (T,) bool mask as (start, stop) frame pairs, stop exclusive."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def dilate(mask: np.ndarray, frames: int) -> np.ndarray:
    """(T,) bool mask grown by `frames` on both sides of each run."""
    mask = np.asarray(mask, bool)
    out = mask.copy()
    for a, b in runs(mask):
        out[max(a - frames, 0):b + frames] = True
    return out


def gaps(valid: np.ndarray) -> list[tuple[int, int]]:
    """(a, b) of each run of invalid frames with valid frames a before and b after it (a < b - 1); runs at the
    start or end of the sequence have no frame on one side and are not gaps."""
    idx = np.flatnonzero(np.asarray(valid, dtype=bool))
    return [(int(a), int(b)) for a, b in zip(idx[:-1], idx[1:]) if b - a > 1]


def clean_runs(mask: np.ndarray, bridge: int, min_frames: int) -> np.ndarray:
    """(T,) bool mask with its False gaps of at most `bridge` frames between two runs filled, then its runs shorter
    than `min_frames` dropped: a per-frame threshold on a noisy signal flickers."""
    out = np.asarray(mask, bool).copy()
    for a, b in gaps(out):
        if b - a - 1 <= bridge:
            out[a + 1:b] = True
    for a, b in runs(out):
        if b - a < min_frames:
            out[a:b] = False
    return out


def hold_nearest(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """values (T,...) with every invalid frame replaced by the nearest valid frame's value (the earlier on a tie).
    At least one frame must be valid."""
    idx = np.flatnonzero(np.asarray(valid, bool))
    if not len(idx):
        raise ValueError("hold_nearest needs at least one valid frame")
    t = np.arange(len(values))
    after = idx[np.clip(np.searchsorted(idx, t), 0, len(idx) - 1)]
    before = idx[np.clip(np.searchsorted(idx, t, side="right") - 1, 0, len(idx) - 1)]
    return np.asarray(values)[np.where(np.abs(t - before) <= np.abs(after - t), before, after)]
