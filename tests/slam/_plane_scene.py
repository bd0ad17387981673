"""A textured plane seen by a moving camera, rendered analytically (no renderer): colour by remapping a texture,
depth by ray-plane intersection. World = the first camera frame; the plane is z = DEPTH in it."""

from __future__ import annotations

import cv2
import numpy as np

from egoaero.geometry import se3, so3

W, H = 320, 240
K = np.array([[300.0, 0, W / 2], [0, 300.0, H / 2], [0, 0, 1]])
DEPTH = 1.0
TEXTURE_M = 2.0  # the texture spans 2 m x 2 m of the plane, centred on the first camera's axis
TEXTURE_PX = 1024


def texture(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = np.zeros((TEXTURE_PX, TEXTURE_PX), np.float32)
    for scale in (4, 16, 64):  # blobs at several scales give corners at every pyramid level
        small = rng.random((TEXTURE_PX // scale, TEXTURE_PX // scale)).astype(np.float32)
        img += cv2.resize(small, (TEXTURE_PX, TEXTURE_PX), interpolation=cv2.INTER_CUBIC)
    img = (255 * (img - img.min()) / (img.max() - img.min())).astype(np.uint8)
    return np.repeat(img[..., None], 3, axis=2)


def trajectory(frames: int, step_m: float = 0.004, step_deg: float = 0.3, seed: int = 1) -> np.ndarray:
    """(frames,4,4) camera-to-world poses: a smooth wander starting at the identity."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None]
    phase = rng.uniform(0, 2 * np.pi, (1, 6))
    xi = np.sin(0.15 * t + phase) - np.sin(phase)
    poses = np.tile(np.eye(4), (frames, 1, 1))
    poses[:, :3, 3] = xi[:, :3] * step_m * 5
    poses[:, :3, :3] = so3.exp(np.radians(xi[:, 3:] * step_deg * 5))
    return poses


def render(pose: np.ndarray, tex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """rgb (H,W,3) uint8 and depth (H,W) float32 metres of the plane from camera-to-world `pose`."""
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    R, c = pose[:3, :3], pose[:3, 3]
    d = rays @ R.T
    s = (DEPTH - c[2]) / d[..., 2]
    X = c + s[..., None] * d
    px = ((X[..., 0] / TEXTURE_M + 0.5) * TEXTURE_PX).astype(np.float32)
    py = ((X[..., 1] / TEXTURE_M + 0.5) * TEXTURE_PX).astype(np.float32)
    rgb = cv2.remap(tex, px, py, cv2.INTER_LINEAR)
    depth = (s * rays[..., 2]).astype(np.float32)
    return rgb, depth


def world_points(pose: np.ndarray, depth: np.ndarray) -> np.ndarray:
    from egoaero.geometry.camera import backproject

    pts, _ = backproject(depth, K)
    return se3.transform_points(pose, pts)
