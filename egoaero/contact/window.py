"""The active window W and its temporal machinery: segments, the boundary taper b_t and the triangular-kernel
smoothing of corrections (paper appendix, "Active window" and "Temporal smoothing")."""

from __future__ import annotations

import numpy as np

from egoaero.contact.config import WindowConfig
from egoaero.timeline import dilate, runs


def active_window(hand_valid: np.ndarray, object_valid: np.ndarray, hand_object_distance: np.ndarray,
                  cfg: WindowConfig, stage_prior: np.ndarray | None = None) -> np.ndarray:
    """The active frame set W, (T,) bool.

    Args:
        hand_valid, object_valid: (T,) bool.
        hand_object_distance: (T,) metres, the nearest fingertip pad's distance statistic (NaN without a pose).
        stage_prior: optional (T,) bool, the frames of the grasp, move and place stages (a semantic or scripted
            operation prior); they are padded by cfg.stage_padding frames and W is kept inside them.
    """
    T = len(hand_valid)
    d = np.asarray(hand_object_distance, float)
    near = np.where(np.isfinite(d), d, np.inf) < cfg.max_distance
    w = np.asarray(hand_valid, bool) & np.asarray(object_valid, bool) & near
    r = cfg.frame_ranges
    if r:
        scripted = np.zeros(T, bool)
        for start, stop in zip(r[::2], r[1::2]):
            scripted[int(start):int(stop)] = True
        w &= scripted
    if stage_prior is not None:
        prior = np.asarray(stage_prior, bool)
        if prior.shape != (T,):
            raise ValueError(f"stage_prior must be ({T},) bool, got {prior.shape}")
        w &= dilate(prior, cfg.stage_padding)
    return w


def boundary_taper(active: np.ndarray, frames: int) -> np.ndarray:
    """b_t (T,) in [0,1]: a linear ramp over the first and last `frames` frames of each active segment
    ((k+1)/(frames+1) at the k-th frame from an end), 1 inside, 0 outside W. A segment shorter than 2*frames+1
    never reaches 1 (it is all transition)."""
    b = np.zeros(len(active))
    for a, s in runs(active):
        k = np.arange(s - a)
        b[a:s] = np.minimum(1.0, np.minimum(k + 1, s - a - k) / (frames + 1.0))
    return b


def triangular_kernel(window: int) -> np.ndarray:
    """(window,) the finite triangular kernel K(k) proportional to (h + 1 - |k|) for k = -h..h, h = window // 2,
    summing to 1."""
    h = window // 2
    k = (h + 1.0 - np.abs(np.arange(-h, h + 1))).astype(float)
    return k / k.sum()


def smooth_on_segments(values: np.ndarray, active: np.ndarray, window: int, taper: np.ndarray,
                       present: np.ndarray | None = None) -> np.ndarray:
    """The paper's b_t sum_{tau in N(t)} K(t - tau) x_tau over each active segment separately.

    The kernel is renormalised where the window leaves the segment (the segment's ends have fewer neighbours), so
    a constant correction stays constant before the taper; frames outside W are 0. Each output is a convex
    combination of inputs times b_t <= 1, so a norm bound on the inputs still holds.

    Args:
        values: (T, ...) per-frame corrections (e.g. (T,3) translations or (T,5,3) finger offsets), any frame.
        active: (T,) bool W. taper: (T,) b_t.
    """
    values = np.asarray(values, float)
    out = np.zeros_like(values)
    kernel = triangular_kernel(window)
    h = window // 2
    T = len(values)
    flat = values.reshape(T, -1)
    res = out.reshape(T, -1)
    if present is None:
        mask = np.ones_like(flat)
    else:
        p = np.asarray(present, float)
        mask = np.broadcast_to(p.reshape(p.shape + (1,) * (values.ndim - p.ndim)), values.shape).reshape(T, -1)
    for a, s in runs(active):
        n = s - a
        m = np.pad(mask[a:s], ((h, h), (0, 0)))
        seg = np.pad(flat[a:s], ((h, h), (0, 0))) * m
        # Correlation with the symmetric kernel; the same sum over the 0/1 weights renormalises at the ends.
        num = sum(kernel[j] * seg[j:j + n] for j in range(window))
        den = sum(kernel[j] * m[j:j + n] for j in range(window))
        res[a:s] = np.divide(num, den, out=np.zeros_like(num), where=den > 0)
    return out * np.asarray(taper, float).reshape(-1, *([1] * (values.ndim - 1)))
