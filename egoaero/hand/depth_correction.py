"""The paper's RGB-D global translation correction of the hand: Delta p_t from the depth image.

Per frame (correct_frame): the predicted mesh is projected into the depth image (K); only vertices that face
the camera (normal against the viewing ray) and lie on the front surface of the predicted mesh (a vertex-splat
z-buffer) are used, and only where the hand mask holds (when given) and the object mask does not. Each such
vertex queries the RGB-aligned depth in a small window around its pixel (median of the valid, in-mask values)
and back-projects it along its own viewing ray: r_i = o_i - v_i is the residual between the observed hand
surface point and the predicted vertex. Delta p is the robust mean of the residuals by IRLS (egoaero.geometry.
robust kernel, started from their median), with observations far in front of the corrected vertex rejected as
occluders (the object, the other hand) and far behind as background. The vertices are re-projected with the
new translation and the depth re-queried a few times (projective association). A frame with fewer than
`min_inliers` residuals within `inlier_threshold` of the solution has no trusted Delta p.

Over time (smooth_corrections): a windowed median rejects outlying frames and the window's mean of the rest is
the frame's Delta p; frames without a trusted value take the value interpolated from their neighbours.

The correction is a translation only: articulation, orientation and shape are left as predicted.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egoaero.geometry.camera import project
from egoaero.geometry.robust import RobustKernel
from egoaero.hand.config import DepthCorrectionConfig, SmoothingConfig

_IRLS_STEPS = 8
_MODE_BIN = 0.005  # metres: histogram bin of the depth residuals for the starting cluster
_MODE_SUPPORT = 0.3
_DAMPING = 0.1  # see _robust_translation: lateral directions lean on the point-to-point median


@dataclass(frozen=True)
class FrameCorrection:
    """delta: (3,) camera frame, metres, NaN when not trusted; inliers: residuals within the inlier threshold;
    candidates: visible vertices that found an observed depth."""

    delta: np.ndarray
    inliers: int
    candidates: int


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,3) unit area-weighted vertex normals of a mesh (vertices (V,3), faces (F,3) wound outward)."""
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # length = 2 x area: area weighting
    n = np.stack([np.bincount(faces.ravel(), np.repeat(fn[:, k], 3), minlength=len(vertices)) for k in range(3)], 1)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _barycentric_grid(n: int) -> np.ndarray:
    """(M,3) barycentric weights of a triangle's points on an n-step grid (corners, edges and inside)."""
    w = [(i / n, j / n, (n - i - j) / n) for i in range(n + 1) for j in range(n + 1 - i)]
    return np.asarray(w)


_SPLAT_WEIGHTS = _barycentric_grid(3)


def visible_vertices(vertices: np.ndarray, normals: np.ndarray, K: np.ndarray, shape: tuple[int, int],
                     cfg: DepthCorrectionConfig, faces: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices the camera sees on the predicted mesh itself.

    vertices, normals: (V,3) camera frame (metres, unit). shape: image (H,W). faces: (F,3) int; when given, the
    z-buffer splats points spread over every triangle, not only the vertices: a hand mesh whose parts overlap
    (the open hand's capsules, MANO at the joints) has vertices inside other parts, which only the surfaces
    between the other part's vertices hide.
    Returns (visible (V,) bool, pix (V,2) int (row, col), clipped into the image).
    """
    H, W = shape
    uv, z = project(vertices, K)
    inside = np.isfinite(uv).all(axis=1)
    inside &= (uv[:, 0] > -0.5) & (uv[:, 0] < W - 0.5) & (uv[:, 1] > -0.5) & (uv[:, 1] < H - 0.5)
    pix = np.zeros((len(vertices), 2), np.int64)
    pix[inside] = np.rint(uv[inside][:, ::-1]).astype(np.int64)
    pix[:, 0] = np.clip(pix[:, 0], 0, H - 1)
    pix[:, 1] = np.clip(pix[:, 1], 0, W - 1)
    ray = vertices / np.maximum(np.linalg.norm(vertices, axis=1, keepdims=True), 1e-12)
    facing = np.einsum("ij,ij->i", normals, -ray) > cfg.facing_cos
    if not inside.any():
        return inside, pix
    # Vertex-splat z-buffer on the hand's bounding box; the min filter closes the gaps between splats.
    r = cfg.zbuffer_px
    lo = pix[inside].min(axis=0) - r
    hi = pix[inside].max(axis=0) + r + 1
    local = pix - lo
    zbuf = np.full(tuple(hi - lo), np.inf, np.float32)
    np.minimum.at(zbuf, (local[inside, 0], local[inside, 1]), z[inside].astype(np.float32))
    if faces is not None:
        splat = np.einsum("mk,fkj->fmj", _SPLAT_WEIGHTS, vertices[faces]).reshape(-1, 3)
        suv, sz = project(splat, K)
        ok = np.isfinite(suv).all(axis=1)
        sp = np.rint(suv[ok][:, ::-1]).astype(np.int64) - lo
        ok_in = (sp >= 0).all(axis=1) & (sp < hi - lo).all(axis=1)
        np.minimum.at(zbuf, (sp[ok_in, 0], sp[ok_in, 1]), sz[ok][ok_in].astype(np.float32))
    if r > 0:
        zbuf = cv2.erode(zbuf, np.ones((2 * r + 1, 2 * r + 1), np.uint8), borderValue=np.inf)
    front = np.zeros(len(vertices), bool)
    front[inside] = z[inside] <= zbuf[local[inside, 0], local[inside, 1]] + cfg.front_tolerance
    return inside & facing & front, pix


def query_depth(depth: np.ndarray, pix: np.ndarray, allowed: np.ndarray | None, window_px: int) -> np.ndarray:
    """Median of the valid depths (metres, > 0) in a (2w+1)^2 window around each pixel (pix (N,2) row, col),
    counting only pixels where `allowed` (H,W) holds (None: all). (N,) metres, NaN where none qualifies."""
    H, W = depth.shape
    if len(pix) == 0:
        return np.zeros(0)
    off = np.arange(-window_px, window_px + 1)
    rows = np.clip(pix[:, 0, None, None] + off[None, :, None], 0, H - 1)
    cols = np.clip(pix[:, 1, None, None] + off[None, None, :], 0, W - 1)
    values = depth[rows, cols].astype(np.float64).reshape(len(pix), -1)
    ok = np.isfinite(values) & (values > 0)
    if allowed is not None:
        ok &= allowed[rows, cols].reshape(len(pix), -1)
    values[~ok] = np.nan
    out = np.full(len(pix), np.nan)
    some = ok.any(axis=1)
    out[some] = np.nanmedian(values[some], axis=1)
    return out


def _robust_translation(r: np.ndarray, n: np.ndarray, start: np.ndarray, kernel: RobustKernel, reject: float,
                        damping: float) -> np.ndarray:
    """IRLS translation delta (3,) minimising sum rho(n_i . (r_i - delta)) (point-to-plane) from `start`.

    r: (N,3) residuals observed - predicted, metres; n: (N,3) unit predicted normals. Residuals farther than
    `reject` from the current solution get weight 0. The damping (a fraction of the normal matrix's trace) keeps
    the directions few normals see (across the viewing ray, for a hand seen face-on) near `start`.
    """
    delta = start
    s = np.einsum("ij,ij->i", n, r)
    for _ in range(_IRLS_STEPS):
        e = s - n @ delta
        w = np.where(np.abs(e) <= reject, kernel.weight(e), 0.0)
        if w.sum() <= 0:
            break
        A = (w[:, None, None] * n[:, :, None] * n[:, None, :]).sum(axis=0)
        lam = damping * np.trace(A) / 3.0
        b = (w[:, None] * n * s[:, None]).sum(axis=0) + lam * start
        delta = np.linalg.solve(A + lam * np.eye(3), b)
    return delta


def _farthest_mode(r: np.ndarray, margin: float) -> np.ndarray:
    """Start of the IRLS: the median residual of the farthest well-supported cluster of depth residuals.

    Occluders (the object, the other hand) can only be in front of the hand, so when the residuals along the
    rays form several clusters, the farthest one with at least `_MODE_SUPPORT` of the largest cluster's support
    is the hand; this matters without an object mask. r: (N,3) metres, N > 0.
    """
    along = r[:, 2]
    bins = np.arange(along.min(), along.max() + 2 * _MODE_BIN, _MODE_BIN)
    hist, _ = np.histogram(along, bins)
    support = np.convolve(hist, np.ones(3), mode="same")
    strong = np.flatnonzero(support >= _MODE_SUPPORT * support.max())
    peak = 0.5 * (bins[strong[-1]] + bins[strong[-1] + 1])
    near = np.abs(along - peak) <= margin
    return np.median(r[near], axis=0)


def correct_frame(vertices: np.ndarray, faces: np.ndarray, depth: np.ndarray, K: np.ndarray,
                  hand_mask: np.ndarray | None, object_mask: np.ndarray | None,
                  cfg: DepthCorrectionConfig) -> FrameCorrection:
    """Delta p for one frame.

    vertices: (V,3) predicted hand vertices, camera frame, metres; faces: (F,3) int, wound outward.
    depth: (H,W) metres, 0 = invalid, aligned with the RGB image; K: (3,3) pixels.
    hand_mask, object_mask: (H,W) bool or None (without a hand mask, depth gating alone separates the hand).
    """
    normals = vertex_normals(vertices, faces)
    allowed = None if hand_mask is None else hand_mask.astype(bool)
    if object_mask is not None:  # pixels of the object are never the hand's surface (it occludes the hand there)
        allowed = ~object_mask.astype(bool) if allowed is None else allowed & ~object_mask.astype(bool)
    kernel = RobustKernel(cfg.kernel, cfg.kernel_scale)
    delta = np.zeros(3)
    r = n = np.zeros((0, 3))
    for it in range(cfg.iterations):
        moved = vertices + delta
        visible, pix = visible_vertices(moved, normals, K, depth.shape, cfg)
        idx = np.flatnonzero(visible)
        z_obs = query_depth(depth, pix[idx], allowed, cfg.window_px)
        found = np.isfinite(z_obs)
        idx, z_obs = idx[found], z_obs[found]
        p = moved[idx]
        # The observed surface point on the vertex's own viewing ray, minus the vertex (which lies on that ray).
        r = p * (z_obs / p[:, 2] - 1.0)[:, None]
        near = np.linalg.norm(r, axis=1) <= cfg.gate
        if near.sum() < cfg.min_inliers:
            return FrameCorrection(np.full(3, np.nan), int(near.sum()), len(idx))
        r, n = r[near], normals[idx][near]
        start = _farthest_mode(r, cfg.occlusion_margin) if it == 0 else np.zeros(3)
        step = _robust_translation(r, n, start, kernel, cfg.occlusion_margin, _DAMPING)
        delta = delta + step
        r = r - step
        if np.linalg.norm(step) < 1e-5:
            break
    inliers = int((np.abs(np.einsum("ij,ij->i", n, r)) < cfg.inlier_threshold).sum())
    trusted = inliers >= cfg.min_inliers
    return FrameCorrection(delta if trusted else np.full(3, np.nan), inliers, len(r))


def smooth_corrections(raw: np.ndarray, valid: np.ndarray, cfg: SmoothingConfig) -> np.ndarray:
    """Robust temporal smoothing of per-frame Delta p.

    raw: (T,3) metres, NaN where the frame has no trusted value; valid: (T,) bool hand frames.
    Returns (T,3) metres on valid frames (interpolated from neighbours where no value is trusted nearby; zero
    when the sequence has no trusted value at all), NaN on invalid frames.
    """
    T = len(raw)
    h = cfg.window // 2
    trusted = np.isfinite(raw).all(axis=1) & valid
    out = np.full((T, 3), np.nan)
    for t in range(T):
        window = raw[max(0, t - h) : t + h + 1][trusted[max(0, t - h) : t + h + 1]]
        if len(window) == 0:
            continue
        median = np.median(window, axis=0)
        keep = np.linalg.norm(window - median, axis=1) <= cfg.outlier
        out[t] = window[keep].mean(axis=0) if keep.any() else median
    known = np.isfinite(out).all(axis=1)
    frames = np.arange(T)
    if not known.any():
        out[:] = 0.0
    else:
        for k in range(3):
            out[~known, k] = np.interp(frames[~known], frames[known], out[known, k])
    out[~valid] = np.nan
    return out
