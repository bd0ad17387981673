"""A small synthetic RGB-D view of the open hand for the hand-stage tests: the posed mesh splatted densely into
a depth image (no renderer needed), with a table behind it and optionally an occluding box in front."""

from __future__ import annotations

import numpy as np
import trimesh

from egoaero.hand.model import OpenHand

W, H, F = 200, 160, 260.0
K = np.array([[F, 0.0, W / 2], [0.0, F, H / 2], [0.0, 0.0, 1.0]])


def hand_pose(x: float = 0.0, y: float = 0.01, z: float = 0.42, yaw: float = 0.0) -> np.ndarray:
    """Hand-to-camera pose with the back of the hand toward the camera (hand z -> camera -z)."""
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0]) @ Rz
    T[:3, 3] = (x - 0.05, y, z)
    return T


def articulation(flex: float = 0.25) -> np.ndarray:
    rv = np.zeros((16, 3))
    rv[1:, 1] = flex  # flexion about each bone's local y
    return rv


def render(hand: OpenHand, vertices: np.ndarray, table_z: float | None = 0.6,
           box: tuple[int, int, int, int, float] | None = None, seed: int = 0
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth (H,W) metres, hand mask and box (object) mask (H,W) bool of the posed mesh vertices (V,3)."""
    mesh = trimesh.Trimesh(vertices, hand.faces, process=False)
    pts, _ = trimesh.sample.sample_surface(mesh, 1_000_000, seed=seed)
    uv = pts[:, :2] / pts[:, 2:] * F + np.array([W / 2, H / 2])
    px = np.rint(uv).astype(int)
    ok = (px[:, 0] >= 0) & (px[:, 0] < W) & (px[:, 1] >= 0) & (px[:, 1] < H)
    # Only samples near a pixel's centre: a sensor reads the depth at the centre, not the nearest in the pixel.
    ok &= (np.abs(uv - px) < 0.2).all(axis=1)
    zbuf = np.full((H, W), np.inf)
    np.minimum.at(zbuf, (px[ok, 1], px[ok, 0]), pts[ok, 2])
    hand_mask = np.isfinite(zbuf)
    depth = np.where(hand_mask, zbuf, 0.0 if table_z is None else table_z)
    obj = np.zeros((H, W), bool)
    if box is not None:
        r0, r1, c0, c1, z = box
        obj[r0:r1, c0:c1] = True
        depth[obj] = z
        hand_mask &= ~obj
    return depth.astype(np.float32), hand_mask, obj
