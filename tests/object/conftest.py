"""Synthetic object observations for the tracker tests, without the SAPIEN renderer.

A tiny exact z-buffer rasteriser: each pixel centre's ray is intersected with every triangle's plane (so depth is
exact, not interpolated), which is all the trackers need from a renderer and runs in milliseconds for meshes of a
few hundred faces. Reused by every tracker test through the fixtures at the bottom (or import the functions).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
import trimesh

from egoaero.geometry import se3, so3
from egoaero.object.observation import ObjectObservation, ObservationConfig, observe

WIDTH, HEIGHT = 640, 480
K_DEFAULT = np.array([[605.0, 0.0, 320.0], [0.0, 605.0, 240.0], [0.0, 0.0, 1.0]])


def box_mesh(extents: tuple[float, float, float] = (0.08, 0.05, 0.03)) -> trimesh.Trimesh:
    """Box centred on its frame's origin, extents in metres."""
    return trimesh.creation.box(extents=extents)


def box_and_cylinder_mesh() -> trimesh.Trimesh:
    """An 8x5x3 cm box with an off-centre cylinder (r 1.2 cm, 4 cm long) standing on its top face: no symmetry
    that would make a pose ambiguous. Object frame at the box centre, metres."""
    box = box_mesh()
    cyl = trimesh.creation.cylinder(radius=0.012, height=0.04, sections=24)
    # Cylinder axis along the object's z, base on the box's +z face, shifted towards +x/+y.
    cyl.apply_translation([0.022, 0.010, 0.015 + 0.02])
    return trimesh.util.concatenate([box, cyl])


def render_depth(mesh: trimesh.Trimesh, T_obj_to_cam: np.ndarray, K: np.ndarray = K_DEFAULT,
                 size: tuple[int, int] = (WIDTH, HEIGHT), near: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Exact depth of a mesh seen by a pinhole camera.

    Args:
        mesh: triangle mesh in its object frame, metres.
        T_obj_to_cam: (4,4) object-to-camera pose (OpenCV camera frame), metres.
        K: (3,3) intrinsics, pixels; pixel (0,0)'s centre is at (u, v) = (0, 0).
        size: image (W, H).
        near: triangles with a vertex closer than this (metres) are skipped.

    Returns:
        depth: (H,W) float32 z depth, metres, 0 where the mesh is not hit.
        mask: (H,W) bool, pixels the mesh covers.
    """
    W, H = size
    V = se3.transform_points(T_obj_to_cam, np.asarray(mesh.vertices, float))  # (V,3) camera frame
    tri = V[np.asarray(mesh.faces)]  # (F,3,3)
    uvw = tri @ K.T
    uv = uvw[..., :2] / uvw[..., 2:3]  # (F,3,2) pixels
    zbuf = np.full((H, W), np.inf)
    Kinv = np.linalg.inv(K)
    for f in range(len(tri)):
        if tri[f, :, 2].min() < near:
            continue
        lo = np.maximum(np.ceil(uv[f].min(axis=0)), 0).astype(int)
        hi = np.minimum(np.floor(uv[f].max(axis=0)), [W - 1, H - 1]).astype(int)
        if (hi < lo).any():
            continue
        us, vs = np.meshgrid(np.arange(lo[0], hi[0] + 1, dtype=float), np.arange(lo[1], hi[1] + 1, dtype=float))
        a, b, c = uv[f]
        # Edge functions of the projected triangle; a pixel is inside when all agree in sign (either winding).
        e0 = (b[0] - a[0]) * (vs - a[1]) - (b[1] - a[1]) * (us - a[0])
        e1 = (c[0] - b[0]) * (vs - b[1]) - (c[1] - b[1]) * (us - b[0])
        e2 = (a[0] - c[0]) * (vs - c[1]) - (a[1] - c[1]) * (us - c[0])
        inside = ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))
        if not inside.any():
            continue
        n = np.cross(tri[f, 1] - tri[f, 0], tri[f, 2] - tri[f, 0])
        rays = np.stack([us, vs, np.ones_like(us)], axis=-1) @ Kinv.T  # z = 1
        denom = rays @ n
        ok = inside & (np.abs(denom) > 1e-12)
        z = np.where(ok, (n @ tri[f, 0]) / np.where(ok, denom, 1.0), np.inf)
        block = zbuf[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1]
        np.minimum(block, np.where(z > near, z, np.inf), out=block)
    mask = np.isfinite(zbuf)
    return np.where(mask, zbuf, 0.0).astype(np.float32), mask


@dataclass(frozen=True)
class HandRect:
    """A rectangular hand occluder in front of the object: pixel rows [r0, r1) and columns [c0, c1), at a
    constant depth (metres; None = 3 cm in front of the object's nearest visible point)."""

    r0: int
    r1: int
    c0: int
    c1: int
    depth: float | None = None


def render_observation(T_obj_to_cam: np.ndarray, index: int, mesh: trimesh.Trimesh | None = None,
                       K: np.ndarray = K_DEFAULT, size: tuple[int, int] = (WIDTH, HEIGHT),
                       hand: HandRect | None = None, depth_noise: float = 0.0, seed: int = 0,
                       empty_mask: bool = False, cfg: ObservationConfig | None = None) -> ObjectObservation:
    """Render one frame of `mesh` at `T_obj_to_cam` and cut out its ObjectObservation.

    Args:
        T_obj_to_cam: (4,4) object-to-camera pose, metres.
        index: frame index.
        mesh: object mesh (object frame, metres); default box_and_cylinder_mesh().
        hand: optional rectangular occluder; its pixels form the hand mask and hide the object.
        depth_noise: std of Gaussian depth noise, metres (0 = exact).
        seed: seeds the random RGB texture and the noise.
        empty_mask: give an all-false object mask (a frame where the segmenter found nothing).
        cfg: observation settings (default ObservationConfig()).
    """
    mesh = box_and_cylinder_mesh() if mesh is None else mesh
    rng = np.random.default_rng(seed + 7919 * index)
    W, H = size
    depth, obj = render_depth(mesh, T_obj_to_cam, K, size)
    hand_mask = np.zeros((H, W), bool)
    if hand is not None:
        hand_mask[hand.r0:hand.r1, hand.c0:hand.c1] = True
        hd = hand.depth if hand.depth is not None else (depth[obj].min() - 0.03 if obj.any() else 0.3)
        depth = depth.copy()
        depth[hand_mask] = hd
        obj = obj & ~hand_mask
    if depth_noise > 0:
        depth = np.where(depth > 0, depth + rng.normal(0.0, depth_noise, depth.shape), 0.0).astype(np.float32)
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    object_mask = np.zeros_like(obj) if empty_mask else obj
    return observe(index, rgb, depth, K, object_mask, hand_mask if hand is not None else None,
                   cfg or ObservationConfig())


def motion_poses(n: int, rot_deg_per_frame: float = 2.0, trans_mm_per_frame: float = 3.0,
                 distance: float = 0.4) -> np.ndarray:
    """(n,4,4) object-to-camera poses: the object `distance` m in front of the camera, turned so that its +x, +y
    and +z faces (and the cylinder of box_and_cylinder_mesh) face the camera, spinning about an axis near the
    viewing direction (so those faces stay in view and the alignment stays well-posed) and drifting sideways."""
    # Rows of R0: the camera's axes written in the object frame; the camera looks along -(1, 0.8, 1.2).
    z = -np.array([1.0, 0.8, 1.2])
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    R0 = np.stack([x, np.cross(z, x), z])
    axis = np.array([0.25, -0.2, 1.0])
    axis /= np.linalg.norm(axis)
    step = np.array([1.0, -0.5, 0.3])
    step *= trans_mm_per_frame * 1e-3 / np.linalg.norm(step)
    poses = np.empty((n, 4, 4))
    for i in range(n):
        R = so3.exp(axis * np.deg2rad(rot_deg_per_frame) * i) @ R0
        poses[i] = se3.make_pose(R, np.array([0.0, 0.0, distance]) + step * i)
    return poses


@pytest.fixture
def object_mesh() -> trimesh.Trimesh:
    """The default non-symmetric test object (box + off-centre cylinder)."""
    return box_and_cylinder_mesh()


@pytest.fixture
def render_obs() -> Callable[..., ObjectObservation]:
    """`render_observation(T_obj_to_cam, index, mesh=None, K=..., size=..., hand=None, ...)`."""
    return render_observation


@pytest.fixture
def gt_poses() -> np.ndarray:
    """(30,4,4) object-to-camera ground-truth poses, 2 deg and 3 mm per frame."""
    return motion_poses(30)
