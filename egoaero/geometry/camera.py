"""Pinhole camera: projection, back-projection, point and normal maps.

Camera frame is OpenCV's: x right, y down, z forward (metres). Pixel
coordinates ``(u, v)`` are (column, row) with the centre of pixel (0, 0) at
(0, 0). ``K`` is the 3x3 intrinsic matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``
in pixels. A depth of 0 (or non-finite) marks an invalid pixel.
"""

from __future__ import annotations

import numpy as np


def _check_K(K: np.ndarray) -> np.ndarray:
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3):
        raise ValueError(f"K must be (3, 3), got {K.shape}")
    return K


def project(points_cam: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project camera-frame points to pixels.

    Args:
        points_cam: (N, 3) points in the camera frame, metres.
        K: (3, 3) intrinsics, pixels.

    Returns:
        uv: (N, 2) pixel coordinates (u = column, v = row); NaN for points
            with depth <= 0, which have no image.
        depth: (N,) z coordinate, metres.
    """
    p = np.asarray(points_cam, dtype=float).reshape(-1, 3)
    K = _check_K(K)
    z = p[:, 2]
    in_front = z > 0.0
    safe_z = np.where(in_front, z, 1.0)
    h = p @ K.T
    uv = h[:, :2] / safe_z[:, None]
    uv[~in_front] = np.nan
    return uv, z.copy()


def pixel_rays(shape: tuple[int, int], K: np.ndarray) -> np.ndarray:
    """Rays ``K^-1 [u, v, 1]`` of every pixel, with z = 1.

    Args:
        shape: image (H, W).
        K: (3, 3) intrinsics, pixels.

    Returns:
        (H, W, 3) rays in the camera frame (unit depth, so metres per metre of depth).
    """
    K = _check_K(K)
    H, W = shape
    v, u = np.mgrid[0:H, 0:W].astype(float)
    pix = np.stack([u, v, np.ones_like(u)], axis=-1)
    return pix @ np.linalg.inv(K).T


def valid_depth(depth: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels with a finite, positive depth."""
    depth = np.asarray(depth, dtype=float)
    return np.isfinite(depth) & (depth > 0.0)


def point_map(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Per-pixel camera-frame 3D points.

    Args:
        depth: (H, W) depth along z, metres; 0 = invalid.
        K: (3, 3) intrinsics, pixels.

    Returns:
        (H, W, 3) points in the camera frame, metres; (0, 0, 0) at invalid pixels.
    """
    depth = np.asarray(depth, dtype=float)
    ok = valid_depth(depth)
    return pixel_rays(depth.shape, K) * np.where(ok, depth, 0.0)[..., None]


def backproject(
    depth: np.ndarray, K: np.ndarray, mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project the valid (and masked) pixels of a depth image.

    Args:
        depth: (H, W) depth along z, metres; 0 = invalid.
        K: (3, 3) intrinsics, pixels.
        mask: (H, W) bool, pixels to keep; None = all valid pixels.

    Returns:
        points: (N, 3) camera-frame points, metres, in row-major pixel order.
        pixels: (N, 2) int pixel indices as (row, col) = (v, u).
    """
    depth = np.asarray(depth, dtype=float)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got {depth.shape}")
    keep = valid_depth(depth)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != depth.shape:
            raise ValueError(f"mask shape {mask.shape} differs from depth shape {depth.shape}")
        keep &= mask
    rows, cols = np.nonzero(keep)
    K = _check_K(K)
    z = depth[rows, cols]
    x = (cols - K[0, 2] - K[0, 1] * (rows - K[1, 2]) / K[1, 1]) / K[0, 0]
    y = (rows - K[1, 2]) / K[1, 1]
    points = np.stack([x * z, y * z, z], axis=-1)
    return points, np.stack([rows, cols], axis=-1)


def normal_map(points: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Surface normals of a point map by central differences.

    The normal at (v, u) is ``cross(P[v+1,u] - P[v-1,u], P[v,u+1] - P[v,u-1])``
    normalised, which faces the camera (negative z for a fronto-parallel plane).
    A normal is valid only where the pixel and its four neighbours are valid;
    image-border pixels are invalid.

    Args:
        points: (H, W, 3) camera-frame points, metres.
        valid: (H, W) bool validity of ``points``.

    Returns:
        normals: (H, W, 3) unit normals in the camera frame; zeros where invalid.
        normal_valid: (H, W) bool.
    """
    P = np.asarray(points, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    H, W = valid.shape
    normals = np.zeros((H, W, 3))
    ok = np.zeros((H, W), dtype=bool)
    if H < 3 or W < 3:
        return normals, ok
    dx = P[1:-1, 2:] - P[1:-1, :-2]
    dy = P[2:, 1:-1] - P[:-2, 1:-1]
    n = np.cross(dy, dx)
    norm = np.linalg.norm(n, axis=-1)
    inner = (
        valid[1:-1, 1:-1] & valid[1:-1, 2:] & valid[1:-1, :-2] & valid[2:, 1:-1] & valid[:-2, 1:-1]
    ) & (norm > 0.0)
    normals[1:-1, 1:-1] = np.where(inner[..., None], n / np.where(norm > 0.0, norm, 1.0)[..., None], 0.0)
    ok[1:-1, 1:-1] = inner
    return normals, ok


def depth_to_points_and_normals(
    depth: np.ndarray, K: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Point map and normal map of a depth image.

    Args:
        depth: (H, W) depth along z, metres; 0 = invalid.
        K: (3, 3) intrinsics, pixels.

    Returns:
        points: (H, W, 3) camera-frame points, metres (zeros where depth is invalid).
        normals: (H, W, 3) unit camera-frame normals facing the camera (zeros where invalid).
        normal_valid: (H, W) bool.
    """
    points = point_map(depth, K)
    normals, ok = normal_map(points, valid_depth(depth))
    return points, normals, ok
