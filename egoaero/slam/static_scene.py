"""The static background of an RGB-D frame: what the camera is registered against.

The paper down-weights the hand and the manipulated object in ego-motion; with masks we drop them outright
(grown by a margin, since their edges carry mixed depth). Without masks every pixel counts and the robust
estimators below (RANSAC, KISS-ICP's kernel) treat the moving minority as outliers.
"""

from __future__ import annotations

import cv2
import numpy as np

from egoaero.geometry.camera import backproject
from egoaero.slam.config import StaticSceneConfig


def static_mask(depth: np.ndarray, cfg: StaticSceneConfig, *moving: np.ndarray | None) -> np.ndarray:
    """(H,W) bool: pixels with depth in [min_range, max_range] outside every given moving-part mask.

    Args:
        depth: (H,W) metres, 0 = invalid.
        moving: (H,W) bool masks of moving things (hand, object); None entries are skipped.
    """
    keep = (depth >= cfg.min_range) & (depth <= cfg.max_range)
    masks = [m for m in moving if m is not None]
    if masks:
        union = np.zeros(depth.shape, np.uint8)
        for m in masks:
            union |= m.astype(np.uint8)
        if cfg.mask_dilate_px > 0:
            size = 2 * cfg.mask_dilate_px + 1
            union = cv2.dilate(union, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))
        keep &= union == 0
    return keep


def scan(depth: np.ndarray, K: np.ndarray, keep: np.ndarray, stride: int) -> np.ndarray:
    """(N,3) camera-frame points, metres, of every stride-th kept pixel (the ICP scan)."""
    grid = np.zeros_like(keep)
    grid[::stride, ::stride] = True
    points, _ = backproject(depth, K, keep & grid)
    return points


def lift(depth: np.ndarray, K: np.ndarray, keep: np.ndarray, uv: np.ndarray, step: int
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """3D points and normals at sub-pixel keypoints, from depth alone (no full normal map: cheaper).

    Args:
        depth: (H,W) metres; keep: (H,W) bool usable pixels; uv: (M,2) keypoint positions (u, v), pixels.
        step: px between the keypoint and the neighbours whose cross product gives the normal.

    Returns:
        ok: (M,) bool keypoints with valid depth at the pixel and its 4 neighbours;
        points: (ok.sum(),3) camera frame, metres; normals: (ok.sum(),3) unit, facing the camera.
    """
    h, w = depth.shape
    u = np.round(uv[:, 0]).astype(int)
    v = np.round(uv[:, 1]).astype(int)
    inside = (u >= step) & (u < w - step) & (v >= step) & (v < h - step)
    u, v = np.where(inside, u, step), np.where(inside, v, step)
    offsets = ((0, 0), (step, 0), (-step, 0), (0, step), (0, -step))
    cols = np.stack([u + du for du, _ in offsets], axis=1)
    rows = np.stack([v + dv for _, dv in offsets], axis=1)
    z = depth[rows, cols]
    ok = inside & keep[rows, cols].all(axis=1)
    # A neighbour across a depth edge would tilt the normal: all five must lie within 5% of the centre depth.
    ok &= (np.abs(z - z[:, :1]) < 0.05 * z[:, :1]).all(axis=1)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    pts = np.stack([(cols - cx) * z / fx, (rows - cy) * z / fy, z], axis=-1)[ok]  # (n,5,3)
    n = np.cross(pts[:, 1] - pts[:, 2], pts[:, 3] - pts[:, 4])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    good = norm[:, 0] > 1e-12
    n = n / np.maximum(norm, 1e-12)
    n *= np.where(np.einsum("ij,ij->i", n, pts[:, 0]) > 0, -1.0, 1.0)[:, None]  # face the camera
    ok[np.flatnonzero(ok)[~good]] = False
    return ok, pts[good, 0], n[good]
