"""A truncated signed distance volume of the object in its canonical frame (an :class:`ObjectField`).

The volume is a regular grid of voxel centres ``origin + (i, j, k) * voxel_size`` (canonical object frame,
metres), holding a truncated signed distance normalised by the truncation (``tsdf`` in [-1, 1], positive
outside) and a fusion weight (0 = never observed). Memory is fixed by the grid: two float32 arrays.

Fusion is projective (Curless & Levoy; KinectFusion): a voxel centre ``x`` is mapped into the camera,
``q = T_obj_to_cam x``, projected to its nearest pixel, and compared with that pixel's depth ``d``. Each
observation is folded into a weighted running average, with the weight capped so the volume stays adaptive.
Two kinds of pixel are evidence:

- object pixels (object mask, valid depth) update voxels with ``d - q_z > -truncation`` (the surface band,
  and the free space in front of the object) by ``min(1, c (d - q_z) / truncation)``. The projective
  distance ``d - q_z`` is measured along the camera's z axis; the plane factor ``c = |n . r|`` (normal ``n``
  from the smoothed depth, ``r`` the pixel ray with unit z) makes it the distance to the surface's tangent
  plane, which the projective distance overestimates by 1/cos of the incidence angle. The weight is the
  incidence cosine (grazing depth is the least reliable), and behind the surface it falls linearly to 0 at
  the truncation (Voxblox's drop-off: "the object is at least this thick" is a guess);
- other pixels with valid depth that are neither object nor hand (nor within ``carve_margin_px`` of either)
  carve free space: voxels more than ``truncation`` in front of the measured surface are free. Their value
  is a lower bound on the distance to the object, the angle to the nearest object/hand pixel times the range
  (+1 once that exceeds the truncation). Below +1 it is applied as an inequality: it changes only unobserved
  voxels and voxels whose value says less, i.e. phantom geometry (a pose error, a mask that briefly covered
  the hand). Saturated free space is exact and averaged like any observation.
  Hand pixels are occluders, never evidence of anything.

Voxels that project outside the image, behind the camera, or far behind the measured surface are not touched,
so unobserved space stays unknown (weight 0) and never produces surface in :meth:`TSDFVolume.extract_mesh`.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import trimesh
from skimage.measure import marching_cubes

from egoaero.geometry.distance import distance_to_mask
from egoaero.object.field import FieldSample
from egoaero.object.observation import even_stride

_NEAR_M = 1e-3  # voxels closer to the camera plane than this (or behind it) have no image
_CHUNK_VOXELS = 1 << 16  # voxels per vectorised block: large enough to amortise numpy calls, small for the cache
_MIN_INCIDENCE = 0.05  # weight factor of object pixels seen edge-on, or without a normal
_MIN_PLANE_COS = 0.25  # the tangent plane says little about space far from an edge-on point: shrink <= 4x
_NORMAL_RADIUS_PX = 2  # normals from depth smoothed over (2r+1)^2 object pixels, differenced over +-r pixels


def _view_geometry(depth: np.ndarray, surf: np.ndarray, K: np.ndarray,
                   radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel plane factor and incidence cosine of the object surface seen in a depth image.

    Normals come from the depth averaged over the object pixels of a (2r+1)^2 window and differenced over
    +-r pixels: sensor noise on one-pixel differences would swamp a normal at the metric baseline of a pixel.

    Args:
        depth: (h,w) float32 depth, metres.
        surf: (h,w) bool object pixels with valid depth.
        K: (3,3) intrinsics, pixels.
        radius: r, pixels.

    Returns:
        c_plane: (h,w) float32 |n . r| with r = K^-1 [u, v, 1] (unit z), at least _MIN_PLANE_COS |r|; 1 where
            no normal is known (the projective distance).
        incidence: (h,w) float32 |cos| between the view ray and the normal, at least _MIN_INCIDENCE; that
            minimum where no normal is known (mask borders, where depth is least reliable anyway).
    """
    h, w = depth.shape
    c_plane = np.ones((h, w), np.float32)
    incidence = np.full((h, w), _MIN_INCIDENCE, np.float32)
    r = int(radius)
    if h <= 2 * r or w <= 2 * r or not surf.any():
        return c_plane, incidence
    m = surf.astype(np.float32)
    k = (2 * r + 1, 2 * r + 1)
    num = cv2.boxFilter(np.where(surf, depth, 0.0).astype(np.float32), -1, k, normalize=False,
                        borderType=cv2.BORDER_CONSTANT)
    den = cv2.boxFilter(m, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    z = num / np.maximum(den, 1.0)
    Kinv = np.linalg.inv(K).astype(np.float32)
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    rays = [Kinv[i, 0] * u + Kinv[i, 1] * v + Kinv[i, 2] for i in range(3)]  # (h,w) each; rays[2] == 1
    P = [ray * z for ray in rays]
    c = (slice(r, h - r), slice(r, w - r))
    du = [p[r:h - r, 2 * r:] - p[r:h - r, :w - 2 * r] for p in P]
    dv = [p[2 * r:, r:w - r] - p[:h - 2 * r, r:w - r] for p in P]
    n = [dv[1] * du[2] - dv[2] * du[1], dv[2] * du[0] - dv[0] * du[2], dv[0] * du[1] - dv[1] * du[0]]
    n_norm = np.sqrt(n[0] ** 2 + n[1] ** 2 + n[2] ** 2)
    ray_c = [ray[c] for ray in rays]
    n_dot_r = np.abs(n[0] * ray_c[0] + n[1] * ray_c[1] + n[2] * ray_c[2])
    ok = (surf[c] & surf[r:h - r, 2 * r:] & surf[r:h - r, :w - 2 * r] & surf[2 * r:, r:w - r]
          & surf[:h - 2 * r, r:w - r] & (n_norm > 0))
    safe = np.where(ok, n_norm, 1.0)
    cp = n_dot_r / safe
    ray_norm = np.sqrt(ray_c[0] ** 2 + ray_c[1] ** 2 + 1.0)
    c_plane[c] = np.where(ok, np.maximum(cp, _MIN_PLANE_COS * ray_norm), 1.0)
    incidence[c] = np.where(ok, np.maximum(cp / ray_norm, _MIN_INCIDENCE), _MIN_INCIDENCE)
    return c_plane, incidence


def _pixels_to_occluder(occluder: np.ndarray) -> np.ndarray:
    """(h,w) float32 distance, pixels, from each pixel to the nearest occluder (object or hand) pixel.

    Where an occluder touches the image edge the object may continue outside the image: the occluder is taken
    to go on just past the edge there, and only there. (All of the edge counted once any occluder touched it;
    in a crop cut around the object, the hand always runs off the crop, and every free ray near the crop's
    border then claimed a distance near zero: a phantom surface along the crop's frustum, which the tracker
    sampled as model points 10 cm from the object.) Without any occluder the distance is effectively infinite
    (1e6).
    """
    h, w = occluder.shape
    if not occluder.any():
        return np.full((h, w), 1e6, np.float32)
    padded = np.zeros((h + 2, w + 2), bool)
    padded[1:-1, 1:-1] = occluder
    padded[0, 1:-1], padded[-1, 1:-1] = occluder[0], occluder[-1]
    padded[1:-1, 0], padded[1:-1, -1] = occluder[:, 0], occluder[:, -1]
    return distance_to_mask(padded)[1:-1, 1:-1]


class TSDFVolume:
    """Projective TSDF fusion of masked depth images in the canonical object frame.

    Args:
        origin: (3,) centre of voxel (0, 0, 0), canonical object frame, metres.
        voxel_size: edge of a voxel, metres.
        dims: (nx, ny, nz) voxels per axis, each >= 2.
        truncation: truncation distance, metres (> voxel_size, so the surface band holds voxels on both sides).
        max_weight: cap on a voxel's accumulated weight, so later views keep at least 1/(max_weight+1) of the
            say and the volume stays adaptive (a refined pose can overwrite an early mistake).
        min_surface_voxels: near-surface voxels (|sdf| < voxel_size, observed) needed before :attr:`ready`.
    """

    def __init__(self, origin: np.ndarray, voxel_size: float, dims: tuple[int, int, int], truncation: float,
                 *, max_weight: float = 64.0, min_surface_voxels: int = 200) -> None:
        origin = np.asarray(origin, dtype=float).reshape(-1)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ValueError(f"origin must be a finite (3,) point, got {origin}")
        dims_t = tuple(int(n) for n in dims)
        if len(dims_t) != 3 or min(dims_t) < 2:
            raise ValueError(f"dims must be 3 counts >= 2, got {dims}")
        if not voxel_size > 0:
            raise ValueError(f"voxel_size must be > 0, got {voxel_size}")
        if not truncation > voxel_size:
            raise ValueError(f"truncation ({truncation}) must exceed voxel_size ({voxel_size})")
        if not max_weight > 0:
            raise ValueError(f"max_weight must be > 0, got {max_weight}")
        self.origin = origin
        self.voxel_size = float(voxel_size)
        self.dims: tuple[int, int, int] = dims_t  # type: ignore[assignment]
        self.truncation = float(truncation)
        self.max_weight = float(max_weight)
        self.min_surface_voxels = int(min_surface_voxels)
        self.n_integrated = 0  # integrate calls that carried evidence
        # Unobserved voxels read as free (+1) but weight 0 marks them unknown everywhere it matters.
        self._tsdf = np.ones(dims_t, dtype=np.float32)
        self._weight = np.zeros(dims_t, dtype=np.float32)
        _, ny, nz = dims_t
        self._corner_offsets = np.array([dx * ny * nz + dy * nz + dz
                                         for dx, dy, dz in itertools.product((0, 1), repeat=3)], dtype=np.int64)
        self._surface_count: int | None = 0

    @classmethod
    def around(cls, center: np.ndarray, extent_m: float, voxel_size: float, truncation: float,
               max_dims: int = 128, *, max_weight: float = 64.0, min_surface_voxels: int = 200) -> TSDFVolume:
        """A cube of side ``extent_m`` centred at ``center`` (canonical frame, metres).

        The cube gets ``ceil(extent_m / voxel_size)`` voxels per axis, at most ``max_dims``; where the cap binds
        the voxels grow (so the cube still covers ``extent_m``) and the truncation grows by the same factor, so
        the surface band keeps the thickness in voxels the caller asked for. Memory is 8 bytes per voxel
        (max_dims = 128: 16.8 MB).
        """
        if not extent_m > 0 or not voxel_size > 0:
            raise ValueError(f"extent_m and voxel_size must be > 0, got {extent_m}, {voxel_size}")
        n = int(np.ceil(extent_m / voxel_size - 1e-9))
        if n > max_dims:
            scale = extent_m / (max_dims * voxel_size)
            n, voxel_size, truncation = int(max_dims), extent_m / max_dims, truncation * scale
        n = max(n, 2)
        # Voxel cells (not just centres) tile [center - n*vs/2, center + n*vs/2].
        origin = np.asarray(center, dtype=float).reshape(3) - 0.5 * (n - 1) * voxel_size
        return cls(origin, voxel_size, (n, n, n), truncation, max_weight=max_weight,
                   min_surface_voxels=min_surface_voxels)

    # ------------------------------------------------------------------ state

    @property
    def tsdf(self) -> np.ndarray:
        """(nx,ny,nz) float32 truncated SDF / truncation, in [-1, 1], positive outside (read only)."""
        return self._tsdf

    @property
    def weight(self) -> np.ndarray:
        """(nx,ny,nz) float32 fusion weight; 0 = never observed (read only)."""
        return self._weight

    @property
    def nbytes(self) -> int:
        """Bytes held by the voxel arrays."""
        return self._tsdf.nbytes + self._weight.nbytes

    def voxel_centers(self) -> np.ndarray:
        """(nx,ny,nz,3) float64 voxel centres, canonical object frame, metres."""
        axes = [self.origin[a] + self.voxel_size * np.arange(n) for a, n in enumerate(self.dims)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def surface_voxel_count(self) -> int:
        """Observed voxels within one voxel of the zero level set."""
        if self._surface_count is None:
            near = np.abs(self._tsdf) < self.voxel_size / self.truncation
            self._surface_count = int(np.count_nonzero(near & (self._weight > 0)))
        return self._surface_count

    @property
    def ready(self) -> bool:
        """At least one view fused and at least ``min_surface_voxels`` observed near-surface voxels."""
        return self.n_integrated > 0 and self.surface_voxel_count() >= self.min_surface_voxels

    # ------------------------------------------------------------------ fusion

    def integrate(self, depth: np.ndarray, K: np.ndarray, T_obj_to_cam: np.ndarray, object_mask: np.ndarray,
                  hand_mask: np.ndarray | None = None, weight: float = 1.0, *, carve_margin_px: int = 2,
                  free_weight: float = 0.25) -> bool:
        """Fuse one masked depth image (see the module docstring for the rule).

        Args:
            depth: (h,w) depth along the camera z axis, metres; 0 or non-finite = invalid. May be a crop.
            K: (3,3) intrinsics of that image (of the crop, principal point already shifted), pixels.
            T_obj_to_cam: (4,4) canonical-object-to-camera pose, metres.
            object_mask: (h,w) bool, object pixels.
            hand_mask: (h,w) bool, hand pixels (occluders: no update of any kind), or None.
            weight: weight of this view's observations (e.g. a keyframe's confidence), > 0.
            carve_margin_px: background pixels this close to the object or hand mask do not carve: depth at
                mask borders mixes foreground and background, and carving along such a ray would cut into
                the object's silhouette.
            free_weight: weight of free-space evidence relative to a frontal object pixel: enough to mark
                space known and to carve phantoms away over a few views, small enough that the lower bound
                it carries does not outvote the surface views near the object.

        Returns:
            True when the image carried evidence for at least one voxel.
        """
        depth = np.asarray(depth, dtype=np.float32)
        if depth.ndim != 2:
            raise ValueError(f"depth must be (h, w), got {depth.shape}")
        h, w = depth.shape
        obj = np.asarray(object_mask, dtype=bool)
        hand = np.zeros((h, w), bool) if hand_mask is None else np.asarray(hand_mask, dtype=bool)
        if obj.shape != (h, w) or hand.shape != (h, w):
            raise ValueError(f"masks {obj.shape}, {hand.shape} must match depth {depth.shape}")
        K = np.asarray(K, dtype=float)
        T = np.asarray(T_obj_to_cam, dtype=float)
        if K.shape != (3, 3) or T.shape != (4, 4):
            raise ValueError(f"K must be (3, 3) and T_obj_to_cam (4, 4), got {K.shape}, {T.shape}")
        if not weight > 0:
            raise ValueError(f"weight must be > 0, got {weight}")
        trunc = self.truncation

        valid = np.isfinite(depth) & (depth > 0)
        surf = obj & valid
        occluder = obj | hand
        near_occluder = occluder
        if carve_margin_px > 0 and occluder.any():
            k = 2 * int(carve_margin_px) + 1
            near_occluder = cv2.dilate(occluder.astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)
        free = valid & ~near_occluder
        if not (surf.any() or free.any()):
            return False
        # Each evidence pixel gives a voxel on its ray at depth q_z the value min(1, A + B q_z), with
        # - object pixels: the distance to the surface's tangent plane, c (d - q_z) / trunc, where the plane
        #   factor c = |n . r| (r the pixel ray with unit z) corrects the projective distance d - q_z, which
        #   in front of an obliquely seen surface rises 1/cos too fast (and views then disagree on the
        #   gradient); weighted by the incidence cosine, since grazing depth is the least reliable;
        # - free pixels: a lower bound on the distance to anything the object could be, the angle to the
        #   nearest object/hand pixel (or image edge, if the object leaves the image) times the range,
        #   D q_z / f. A flat +1 would claim the full truncation for voxels that a silhouette passes closely.
        c_plane, incidence = _view_geometry(depth, surf, K, _NORMAL_RADIUS_PX)
        d_px = _pixels_to_occluder(occluder)
        f = float(max(K[0, 0], K[1, 1]))
        # Padded by one pixel of "no evidence" so that voxels projecting outside the image need no test:
        # a voxel is updated iff q_z < zmax(pixel).
        zmax = np.full((h + 2, w + 2), -np.inf, np.float32)
        A = np.zeros((h + 2, w + 2), np.float32)
        B = np.zeros((h + 2, w + 2), np.float32)
        wimg = np.zeros((h + 2, w + 2), np.float32)
        inner = (slice(1, -1), slice(1, -1))
        zmax[inner][surf] = depth[surf] + trunc
        zmax[inner][free] = depth[free] - trunc
        A[inner][surf] = (c_plane * depth)[surf] / trunc
        B[inner][surf] = -c_plane[surf] / trunc
        B[inner][free] = d_px[free] / (f * trunc)
        wimg[inner][surf] = weight * incidence[surf]
        wimg[inner][free] = weight * free_weight
        z_far = float(zmax[inner][surf | free].max())

        box = self._frustum_box(K, T, w, h, z_far)
        if box is None:
            return False
        (i0, i1), (j0, j1), (k0, k1) = box
        _, ny, nz = self.dims
        # Homogeneous pixel of a voxel centre, P' x, with u and v shifted by +1.5 so that floor() gives the
        # nearest pixel's index in the padded lookups (pixel centres sit at integers).
        P = K @ T[:3, :]
        P[0] += 1.5 * P[2]
        P[1] += 1.5 * P[2]
        xs = self.origin[0] + self.voxel_size * np.arange(i0, i1)
        ys = self.origin[1] + self.voxel_size * np.arange(j0, j1)
        zs = self.origin[2] + self.voxel_size * np.arange(k0, k1)
        cj, ck = j1 - j0, k1 - k0
        full_rows = cj == ny and ck == nz
        step = max(1, _CHUNK_VOXELS // (cj * ck))
        zmax_flat, a_flat, b_flat, wimg_flat = zmax.ravel(), A.ravel(), B.ravel(), wimg.ravel()
        tsdf_flat, weight_flat = self._tsdf.reshape(-1), self._weight.reshape(-1)
        drop_start = np.float32(self.voxel_size / trunc)
        any_update = False
        for a in range(i0, i1, step):
            b = min(a + step, i1)
            xa = xs[a - i0:b - i0]
            # The projection is affine in (i, j, k): build each row from per-axis terms with one broadcast.
            hu, hv, hz = (((P[r, 0] * xa + P[r, 3])[:, None] + P[r, 1] * ys[None, :]).astype(np.float32)[:, :, None]
                          + (P[r, 2] * zs).astype(np.float32)[None, None, :] for r in range(3))
            # q_z is affine too, so its minimum over the block is the sum of the per-axis minima.
            behind = (P[2, 0] * xa).min() + P[2, 3] + (P[2, 1] * ys).min() + (P[2, 2] * zs).min() <= 2 * _NEAR_M
            inv_z = np.reciprocal(np.maximum(hz, np.float32(_NEAR_M)) if behind else hz)
            hu *= inv_z
            hv *= inv_z
            np.clip(hu, 0, w + 1, out=hu)
            np.clip(hv, 0, h + 1, out=hv)
            pix = hv.astype(np.int32)
            pix *= w + 2
            pix += hu.astype(np.int32)
            upd = hz < zmax_flat.take(pix)
            if behind:
                upd &= hz > _NEAR_M
            sel = np.flatnonzero(upd)
            if sel.size == 0:
                continue
            any_update = True
            q_z = hz.reshape(-1)[sel]
            p_sel = pix.reshape(-1)[sel]
            new = a_flat.take(p_sel) + b_flat.take(p_sel) * q_z
            np.minimum(new, np.float32(1.0), out=new)
            # Behind the surface the observation is only a guess that the object is thicker than the band:
            # its weight falls linearly from 1 one voxel behind the surface to 0 at the truncation (as in
            # Voxblox), so thin parts and silhouette rays do not pull the surface inwards.
            w_new = wimg_flat.take(p_sel) * np.clip((1.0 + new) / (1.0 - drop_start), np.float32(1e-3), 1.0)
            if full_rows:
                vox = sel + a * ny * nz
            else:
                ii, jj, kk = np.unravel_index(sel, (b - a, cj, ck))
                vox = ((ii + a) * ny + (jj + j0)) * nz + (kk + k0)
            w_old = weight_flat[vox]
            t_old = tsdf_flat[vox]
            # Free-space evidence below saturation is an inequality, sdf >= bound: it acts only on unobserved
            # voxels and on values that say less (phantom geometry). Averaging the bound into values that
            # already agree would drag the accurate surface band down wherever a silhouette passes close by.
            # Saturated (+1) free space is exact, not a bound, and is averaged like any observation.
            agree = (b_flat.take(p_sel) > 0) & (new < 1.0) & (w_old > 0) & (t_old >= new)
            if agree.any():
                keep = ~agree
                vox, w_old, t_old, new, w_new = vox[keep], w_old[keep], t_old[keep], new[keep], w_new[keep]
            w_sum = w_old + w_new
            tsdf_flat[vox] = (t_old * w_old + new * w_new) / w_sum
            weight_flat[vox] = np.minimum(w_sum, np.float32(self.max_weight))
        if any_update:
            self.n_integrated += 1
            self._surface_count = None
        return any_update

    def _frustum_box(self, K: np.ndarray, T: np.ndarray, w: int, h: int,
                     z_far: float) -> tuple[tuple[int, int], ...] | None:
        """Voxel index ranges [lo, hi) per axis of the box around the image's view frustum (near plane at the
        volume's nearest corner, far plane at the farthest evidence), clipped to the volume; None if empty."""
        corners = self.origin + self.voxel_size * (np.array(list(itertools.product((0, 1), repeat=3)))
                                                   * (np.array(self.dims) - 1))
        cz = corners @ T[2, :3] + T[2, 3]
        z_near = max(_NEAR_M, float(cz.min()))
        z_far = min(z_far, float(cz.max()))
        if z_far <= z_near:
            return None
        pix = np.array([[-0.5, -0.5, 1.0], [w - 0.5, -0.5, 1.0], [-0.5, h - 0.5, 1.0], [w - 0.5, h - 0.5, 1.0]])
        rays = pix @ np.linalg.inv(K).T
        cam = np.concatenate([rays * z_near, rays * z_far])
        R, t = T[:3, :3], T[:3, 3]
        obj = (cam - t) @ R  # R^T (q - t), row-wise
        g = (obj - self.origin) / self.voxel_size
        lo = np.maximum(np.floor(g.min(axis=0)).astype(int), 0)
        hi = np.minimum(np.ceil(g.max(axis=0)).astype(int) + 1, np.array(self.dims))
        if np.any(hi <= lo):
            return None
        return tuple((int(a), int(b)) for a, b in zip(lo, hi))

    # ------------------------------------------------------------------ queries

    def _interpolate(self, points: np.ndarray, with_gradient: bool
                     ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        p = np.asarray(points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must be (N, 3), got {p.shape}")
        n = np.array(self.dims)
        g = (p - self.origin) / self.voxel_size
        inside = np.all((g >= 0) & (g <= n - 1), axis=1)  # NaN points fall out here
        g = np.where(inside[:, None], g, 0.0)
        i0 = np.minimum(np.floor(g).astype(np.int64), n - 2)
        f = g - i0
        base = (i0[:, 0] * n[1] + i0[:, 1]) * n[2] + i0[:, 2]
        idx = base[:, None] + self._corner_offsets
        t = self._tsdf.reshape(-1).take(idx).astype(float)
        known = inside & (self._weight.reshape(-1).take(idx).min(axis=1) > 0)  # weights are >= 0
        fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
        gx, gy, gz = 1.0 - fx, 1.0 - fy, 1.0 - fz
        # Corner order (dx, dy, dz) = 000, 001, 010, 011, 100, 101, 110, 111.
        c00 = t[:, 0] * gz + t[:, 1] * fz
        c01 = t[:, 2] * gz + t[:, 3] * fz
        c10 = t[:, 4] * gz + t[:, 5] * fz
        c11 = t[:, 6] * gz + t[:, 7] * fz
        c0 = c00 * gy + c01 * fy
        c1 = c10 * gy + c11 * fy
        value = np.where(known, (c0 * gx + c1 * fx) * self.truncation, 0.0)
        if not with_gradient:
            return value, None, known
        d_fx = c1 - c0
        d_fy = (c01 - c00) * gx + (c11 - c10) * fx
        d_fz = (((t[:, 1] - t[:, 0]) * gy + (t[:, 3] - t[:, 2]) * fy) * gx
                + ((t[:, 5] - t[:, 4]) * gy + (t[:, 7] - t[:, 6]) * fy) * fx)
        grad = np.stack([d_fx, d_fy, d_fz], axis=1) * (self.truncation / self.voxel_size)
        grad[~known] = 0.0
        return value, grad, known

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Trilinearly interpolated signed distance.

        Args:
            points: (N,3) canonical object frame, metres.

        Returns:
            (N,) float64 metres, positive outside, saturating at +-truncation; NaN where any of the 8
            surrounding voxels is unobserved or the point lies outside the grid of voxel centres.
        """
        value, _, known = self._interpolate(points, with_gradient=False)
        value[~known] = np.nan
        return value

    def sdf_and_gradient(self, points: np.ndarray) -> FieldSample:
        """Signed distance and the analytic gradient of the trilinear interpolant.

        Args:
            points: (N,3) canonical object frame, metres.

        Returns:
            FieldSample: sdf (N,) metres (0 where not known), gradient (N,3) d sdf / d point (0 where not
            known; 0 also in saturated free space, where the field carries no direction), known (N,) bool.
        """
        value, grad, known = self._interpolate(points, with_gradient=True)
        assert grad is not None
        return FieldSample(value, grad, known)

    def surface_points(self, max_points: int) -> tuple[np.ndarray, np.ndarray]:
        """Points on the zero level set with outward normals.

        Observed voxels within one voxel of the surface are moved onto it along the field's normal (two
        steps), then an even stride keeps at most ``max_points`` (deterministic).

        Returns:
            points: (N,3) float64 canonical object frame, metres.
            normals: (N,3) float64 unit outward normals (the normalised SDF gradient).
        """
        band = (np.abs(self._tsdf) < self.voxel_size / self.truncation) & (self._weight > 0)
        flat = np.flatnonzero(band.ravel())
        empty = np.zeros((0, 3))
        if flat.size == 0 or max_points <= 0:
            return empty, empty
        ijk = np.stack(np.unravel_index(flat, self.dims), axis=1)
        p = self.origin + self.voxel_size * ijk
        keep = np.ones(len(p), bool)
        for _ in range(2):
            # Step by the distance along the unit normal (the field is a distance): dividing by |g|^2 instead
            # overshoots where the trilinear gradient is damped, e.g. exactly on a voxel centre.
            s, g, known = self.sdf_and_gradient(p)
            gn = np.linalg.norm(g, axis=1)
            keep &= known & (gn > 0.5)  # a sound surface has a unit-ish gradient; weaker ones are edges or noise
            normals = g / np.where(gn > 0, gn, 1.0)[:, None]
            p = p - s[:, None] * normals
        p, normals = p[keep], normals[keep]
        # A surface has the object's inside a voxel behind it. Free space alone is a positive lower bound that
        # falls towards zero at an occluder's silhouette: its band there would pass for surface along the whole
        # frustum of the hand's outline.
        inside, _, known = self.sdf_and_gradient(p - self.voxel_size * normals)
        solid = known & (inside < 0)
        p, normals = p[solid], normals[solid]
        keep = even_stride(len(p), max_points)
        p, normals = p[keep], normals[keep]
        return p, normals

    def extract_mesh(self) -> trimesh.Trimesh | None:
        """Marching-cubes mesh of the zero level set in the canonical object frame (metres).

        Unobserved voxels read as +1 for marching and every triangle with a vertex on a grid edge that touches
        an unobserved voxel is dropped: a crossing there is the boundary between seen and unknown space (e.g.
        the inside of the object beyond the truncation, or its never-seen side), not surface. Faces are wound
        with outward normals. None when nothing observed crosses zero.
        """
        observed = self._weight > 0
        if not observed.any():
            return None
        # March only the observed bounding box (plus one voxel of context) to keep the cost down.
        idx = np.nonzero(observed)
        lo = np.maximum(np.array([i.min() for i in idx]) - 1, 0)
        hi = np.minimum(np.array([i.max() for i in idx]) + 2, np.array(self.dims))
        box = tuple(slice(a, b) for a, b in zip(lo, hi))
        obs = observed[box]
        volume = np.where(obs, self._tsdf[box], np.float32(1.0))
        if volume.min() >= 0.0 or min(volume.shape) < 2:
            return None
        verts, faces, _, _ = marching_cubes(volume, level=0.0)  # grid-index units
        # A vertex lies on the grid edge between floor(v) and ceil(v) (they differ on one axis at most).
        lo_v = np.floor(verts).astype(np.int64)
        hi_v = np.minimum(np.ceil(verts).astype(np.int64), np.array(volume.shape) - 1)
        vert_ok = obs[tuple(lo_v.T)] & obs[tuple(hi_v.T)]
        faces = faces[np.all(vert_ok[faces], axis=1)]
        if len(faces) == 0:
            return None
        mesh = trimesh.Trimesh(vertices=(verts + lo) * self.voxel_size + self.origin, faces=faces, process=False)
        mesh.remove_unreferenced_vertices()
        return mesh

    # ------------------------------------------------------------------ persistence

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Everything needed to rebuild the volume, as arrays (for ``np.savez``)."""
        return {
            "origin": self.origin.copy(),
            "voxel_size": np.asarray(self.voxel_size),
            "truncation": np.asarray(self.truncation),
            "max_weight": np.asarray(self.max_weight),
            "min_surface_voxels": np.asarray(self.min_surface_voxels, dtype=np.int64),
            "n_integrated": np.asarray(self.n_integrated, dtype=np.int64),
            "tsdf": self._tsdf.copy(),
            "weight": self._weight.copy(),
        }

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray]) -> TSDFVolume:
        """Inverse of :meth:`to_arrays` (accepts an ``np.load`` result)."""
        tsdf = np.asarray(d["tsdf"], dtype=np.float32)
        weight = np.asarray(d["weight"], dtype=np.float32)
        if tsdf.ndim != 3 or tsdf.shape != weight.shape:
            raise ValueError(f"tsdf {tsdf.shape} and weight {weight.shape} must be equal 3-D grids")
        vol = cls(np.asarray(d["origin"]), float(d["voxel_size"]), tsdf.shape, float(d["truncation"]),
                  max_weight=float(d["max_weight"]), min_surface_voxels=int(d["min_surface_voxels"]))
        vol._tsdf[...] = tsdf
        vol._weight[...] = weight
        vol.n_integrated = int(d["n_integrated"])
        vol._surface_count = None
        return vol
