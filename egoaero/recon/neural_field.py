"""The online neural object field Ω_Θ: an SDF (and grey value) MLP in the canonical object frame, trained from
keyframe RGB-D observations aligned by the tracker's poses with occlusion-aware ray supervision
(paper: L_obj = λ_surf L_surf + λ_free L_free + λ_occ L_occ + λ_rgb L_rgb + λ_eik L_eik).

Rays come from the keyframes' pixels, each of one kind:

- object pixels with depth: samples within ±truncation of the measured surface regress the projective signed
  distance (L_surf); samples in front of it, beyond the truncation, must read at least the truncation (L_free);
  the surface sample's grey value is regressed by the colour head (L_rgb);
- background pixels with depth (neither object nor hand): everything in front of the measured depth is outside
  the object (L_free as a hinge at 0 — the ray may graze the object, so no distance is implied);
- hand pixels: the hand occludes; only the space in front of it is known to be empty, and nothing behind it is
  supervised (L_occ, a hinge at 0). Pixels without depth supervise nothing.

Rays sample space sparsely; L_free also holds at random points of the field's cube that some keyframe sees past
(a background pixel behind them, or an object pixel whose surface lies behind them): space carving.

L_eik keeps |∇Ω| = 1 at random points in the volume, and the faces of the field's cube read outside (so the
level set closes inside it). The network is a residual on a sphere's SDF around the
observed points (geometric initialisation), so unobserved space is closed smoothly instead of left open; the
support planes (the table the object stood on, egoaero.recon.support) say the space beyond them is outside, by
at least the distance to them, and so do the faces of the convex hull of all the object is known to reach
(egoaero.recon.completion.convex_bounds). The unseen side is completed by the observed surface's symmetry where
it has one (L_sym: a surface of revolution, egoaero.recon.symmetry, or mirror planes, egoaero.recon.mirror) and by
its circular cross-sections where it is a tube that may bend (egoaero.recon.tube: a banana, a tool's shaft).

Implements :class:`egoaero.object.field.ObjectField`, so tracking's E_sdf can use it.
Written by hand: no maintained library trains an SDF from posed, masked RGB-D with these losses on CPU.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import torch
import trimesh
from scipy.spatial import cKDTree
from skimage.measure import marching_cubes

from egoaero.geometry import se3
from egoaero.geometry.plane import Plane
from egoaero.object.field import FieldSample
from egoaero.recon.completion import SeenPast, VirtualSurface, convex_bounds, oriented_normals
from egoaero.recon.mirror import Mirror, MirrorConfig, mirror_prior
from egoaero.recon.symmetry import Revolution, SymmetryConfig, revolution_prior
from egoaero.recon.tube import Tube, TubeConfig, tube_prior


@dataclass(frozen=True)
class LossWeights:
    surf: float = 10.0
    free: float = 1.0
    occ: float = 1.0
    rgb: float = 0.1
    eik: float = 0.1
    support: float = 1.0
    sym: float = 3.0


@dataclass(frozen=True)
class NeuralFieldConfig:
    """conf/recon/default.yaml `neural`."""

    frequencies: int = 6          # positional-encoding octaves
    hidden: int = 64
    layers: int = 3
    truncation: float = 0.01      # metres: half-width of the surface band
    pixel_stride: int = 2         # keyframe pixels used: every stride-th row and column
    rays_per_step: int = 1024
    object_ray_share: float = 0.5  # of each step's rays, drawn from the object's pixels
    surface_samples: int = 4      # per object ray, in the band
    free_samples: int = 4         # per ray, in front of the band / the occluder
    eikonal_points: int = 1024
    iterations: int = 1500
    learning_rate: float = 5e-3
    margin: float = 0.2           # bounding box grown by this share of its size
    hull_band_px: int = 2         # background pixels this close to the silhouette carve nothing
    weights: LossWeights = field(default_factory=LossWeights)
    refine_poses: bool = False    # jointly refine the keyframe poses (all but the first, which anchors the frame)
    pose_learning_rate: float = 1e-3
    pose_warmup: float = 0.2      # share of the iterations the field trains alone before the poses move
    symmetry: SymmetryConfig = field(default_factory=SymmetryConfig)
    mirror: MirrorConfig = field(default_factory=MirrorConfig)
    tube: TubeConfig = field(default_factory=TubeConfig)
    prior_offset_mm: float = 2.0  # a prior's point: the field reads +-this this far out / in along its normal
    prior_free_mm: float = 0.0    # ... and outside out to this along it, where no other known surface is near
    convex_bound: bool = False    # nothing of the object beyond the convex hull of what it is known to reach ...
    convex_margin_mm: float = 3.0  # ... grown by this (egoaero.recon.completion.convex_bounds)
    convex_points: int = 6000     # the hull of an even subsample of those points
    device: str = "cpu"
    seed: int = 0


@dataclass
class View:
    """One keyframe observation. Arrays in the (crop) image grid, h x w.

    Attributes:
        depth: (h,w) float depth along the camera z axis, metres, 0 = invalid.
        K: (3,3) intrinsics of that grid, pixels.
        pose: (4,4) canonical-object-to-camera pose, metres.
        object_mask: (h,w) bool.
        hand_mask: (h,w) bool or None.
        gray: (h,w) uint8 grey image or None (no L_rgb from this view).
    """

    depth: np.ndarray
    K: np.ndarray
    pose: np.ndarray
    object_mask: np.ndarray
    hand_mask: np.ndarray | None = None
    gray: np.ndarray | None = None


_OBJECT, _BACKGROUND, _OCCLUDER, _UNKNOWN = 0, 1, 2, 3


@dataclass
class _Rays:
    """All supervision rays in the canonical frame: origins (R,3), unit directions (R,3), range along the ray to
    the measured surface (R,) metres, kind (R,), grey value (R,) in [0,1] (NaN: none) and the view (R,) index."""

    origin: np.ndarray
    direction: np.ndarray
    distance: np.ndarray
    kind: np.ndarray
    gray: np.ndarray
    view: np.ndarray

    def observed_surface(self) -> np.ndarray:
        """(N,3) the measured surface points of the object rays, canonical frame, metres."""
        obj = self.kind == _OBJECT
        return self.origin[obj] + self.direction[obj] * self.distance[obj, None]


@dataclass
class _Hull:
    """The views stacked for the space tests (V views, crops padded to H x W): intrinsics K (V,3,3) pixels,
    canonical-to-camera rotations R (V,3,3) and translations t (V,3) metres, depth (V,H,W) metres (0: none), label
    (V,H,W) one of _OBJECT/_BACKGROUND/_UNKNOWN (the padding beyond a crop: unknown, so it carves nothing)."""

    K: torch.Tensor
    R: torch.Tensor
    t: torch.Tensor
    depth: torch.Tensor
    label: torch.Tensor


def _rays(views: list[View], stride: int) -> _Rays:
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("o", "d", "r", "k", "g", "v")}
    for index, v in enumerate(views):
        h, w = v.depth.shape
        rows, cols = np.mgrid[0:h:stride, 0:w:stride]
        rows, cols = rows.ravel(), cols.ravel()
        z = v.depth[rows, cols].astype(float)
        ok = np.isfinite(z) & (z > 0)
        obj = v.object_mask[rows, cols]
        hand = np.zeros_like(obj) if v.hand_mask is None else v.hand_mask[rows, cols]
        kind = np.where(obj, _OBJECT, np.where(hand, _OCCLUDER, _BACKGROUND))
        rows, cols, z, kind = rows[ok], cols[ok], z[ok], kind[ok]
        ray_cam = np.stack([(cols - v.K[0, 2]) / v.K[0, 0], (rows - v.K[1, 2]) / v.K[1, 1], np.ones_like(z)], 1)
        length = np.linalg.norm(ray_cam, axis=1)
        inv = se3.inverse(v.pose)
        out["o"].append(np.broadcast_to(inv[:3, 3], (len(z), 3)))
        out["d"].append((ray_cam / length[:, None]) @ inv[:3, :3].T)
        out["r"].append(z * length)
        out["k"].append(kind)
        gray = np.full(len(z), np.nan) if v.gray is None else v.gray[rows, cols].astype(float) / 255.0
        out["g"].append(np.where(kind == _OBJECT, gray, np.nan))
        out["v"].append(np.full(len(z), index))
    cat = {k: np.concatenate(x) if x else np.zeros((0, 3) if k in "od" else 0) for k, x in out.items()}
    return _Rays(cat["o"], cat["d"], cat["r"], cat["k"].astype(np.int64), cat["g"], cat["v"].astype(np.int64))


def _natural_axes(surface: np.ndarray, support: Sequence[Plane]) -> np.ndarray:
    """(3,3) rotation, columns the field's axes in the canonical frame: z up out of the first support plane (the
    table, when one was seen) or along the observed surface's least principal direction, x along its largest
    principal direction in the plane normal to z."""
    centred = surface - surface.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    z = -support[0].normal if support else vt[2]
    flat = centred - np.outer(centred @ z, z)
    _, _, vt = np.linalg.svd(flat, full_matrices=False)
    x = vt[0] - (vt[0] @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _symmetry_prior(surface: np.ndarray, normals: np.ndarray, axes: np.ndarray, seen_past: SeenPast,
                    support: Sequence[Plane], cfg: NeuralFieldConfig) -> Revolution | Mirror | None:
    """The observed surface's symmetry that completes its unseen side: a surface of revolution (the stronger
    model) or, where there is none, mirror planes; None where neither holds."""
    revolution = revolution_prior(surface, normals, axes, seen_past, cfg.symmetry)
    if revolution is not None:
        return revolution
    return mirror_prior(surface, normals, axes, seen_past, cfg.mirror,
                        np.array([p.normal for p in support]).reshape(-1, 3))


def _tube_prior(surface: np.ndarray, normals: np.ndarray, seen_past: SeenPast, symmetry: Revolution | Mirror | None,
                cfg: TubeConfig) -> Tube | None:
    """The tube prior where the symmetry leaves part of the object to it: everywhere beside mirror planes or
    none; beside a surface of revolution only on the points it does not fit, and only where those are a part of
    the object (more than cfg.part_share of it: a tool's shaft) rather than the noise and hand bleed around a
    fit that holds (a ball's 9%: fingers are tubes too, and were completed as a blob on it)."""
    if not isinstance(symmetry, Revolution):
        return tube_prior(surface, normals, seen_past, cfg)
    if 1.0 - symmetry.inliers.mean() <= cfg.part_share:
        return None
    return tube_prior(surface, normals, seen_past, cfg, explained=symmetry.inliers)


def _free_reach(virtual: VirtualSurface, observed: np.ndarray, reach: float, steps: int = 10) -> np.ndarray:
    """(M,) how far (metres, up to `reach`) out along each prior point's normal no other known point (observed
    surface (N,3), or the prior's) comes nearer than 0.7 of the way: the free space in front of it."""
    if reach <= 0:
        return np.zeros(len(virtual))
    tree = cKDTree(np.concatenate([observed, virtual.points]))
    free = np.zeros(len(virtual))
    open_ = np.ones(len(virtual), bool)
    for t in np.linspace(reach / steps, reach, steps):
        d = tree.query(virtual.points + t * virtual.normals)[0]
        open_ &= d >= 0.7 * t
        free[open_] = t
    return free


def _so3_exp(omega: torch.Tensor) -> torch.Tensor:
    """(V,3) rotation vectors -> (V,3,3) rotations (Rodrigues; finite gradients at zero)."""
    theta2 = (omega**2).sum(1, keepdim=True)[..., None] + 1e-12
    theta = torch.sqrt(theta2)
    zero = torch.zeros_like(omega[:, 0])
    wx, wy, wz = omega.unbind(1)
    hat = torch.stack([zero, -wz, wy, wz, zero, -wx, -wy, wx, zero], 1).reshape(-1, 3, 3)
    eye = torch.eye(3, dtype=omega.dtype, device=omega.device).expand_as(hat)
    return eye + torch.sin(theta) / theta * hat + (1 - torch.cos(theta)) / theta2 * hat @ hat


class _Network(torch.nn.Module):
    """Positional encoding -> MLP -> (SDF residual, grey value)."""

    def __init__(self, cfg: NeuralFieldConfig) -> None:
        super().__init__()
        self.freqs = 2.0 ** torch.arange(cfg.frequencies, dtype=torch.float32) * np.pi
        width = 3 + 6 * cfg.frequencies
        layers: list[torch.nn.Module] = []
        for _ in range(cfg.layers):
            layers += [torch.nn.Linear(width, cfg.hidden), torch.nn.Softplus(beta=100)]
            width = cfg.hidden
        self.trunk = torch.nn.Sequential(*layers)
        self.sdf = torch.nn.Linear(width, 1)
        self.gray = torch.nn.Linear(width, 1)
        torch.nn.init.zeros_(self.sdf.weight)  # starts as the sphere prior exactly
        torch.nn.init.zeros_(self.sdf.bias)

    def forward(self, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """u: (N,3) normalised coordinates in [-1,1]^3 -> (N,) SDF residual (normalised units), (N,) grey."""
        x = u[:, :, None] * self.freqs.to(u.device)
        h = self.trunk(torch.cat([u, torch.sin(x).flatten(1), torch.cos(x).flatten(1)], dim=1))
        return self.sdf(h)[:, 0], torch.sigmoid(self.gray(h)[:, 0])


class NeuralObjectField:
    """Ω_Θ in the canonical object frame (metres). Build with :meth:`fit`."""

    def __init__(self, cfg: NeuralFieldConfig, center: np.ndarray, half_extent: float, radius: float,
                 axes: np.ndarray | None = None) -> None:
        self.cfg = cfg
        self.center = np.asarray(center, float)
        # The field's own axes (3,3), columns in the canonical frame: the encoding is not rotation invariant, so
        # the field works in the object's natural frame (up = the table's normal), whatever the canonical frame
        # (the first observing camera's axes) is. The cube center ± half_extent along them is where it is known.
        self.axes = np.eye(3) if axes is None else np.asarray(axes, float)
        self.half_extent = float(half_extent)
        self.radius = float(radius)            # the sphere prior's radius, metres
        torch.manual_seed(cfg.seed)
        self.device = torch.device(cfg.device)
        self.net = _Network(cfg).to(self.device)
        self.losses: dict[str, float] = {}
        # (V,4,4) object-to-camera poses of the views after the joint refinement (the input poses without it).
        self.view_poses = np.zeros((0, 4, 4))
        # The symmetry whose copies of the observed surface supervised the unseen surface (L_sym), or None: a
        # surface of revolution (egoaero.recon.symmetry) or, where there is none, mirror planes (recon.mirror).
        self.symmetry: Revolution | Mirror | None = None
        # The circular cross-sections (egoaero.recon.tube) that completed what the symmetry does not, or None.
        self.tube: Tube | None = None
        self._trained = False

    # -- the SDF -------------------------------------------------------------------------------------------------

    def _sdf_torch(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x (N,3) metres -> SDF (N,) metres and grey (N,)."""
        c = torch.as_tensor(self.center, dtype=torch.float32, device=x.device)
        u = self._local(x - c) / self.half_extent
        residual, gray = self.net(u)
        prior = torch.linalg.norm(x - c, dim=1) - self.radius
        return prior + residual * self.half_extent, gray

    def _local(self, x: torch.Tensor) -> torch.Tensor:
        """(..., 3) canonical-frame offsets -> the same along the field's axes."""
        return x @ torch.as_tensor(self.axes, dtype=x.dtype, device=x.device)

    def _cube_points(self, unit: torch.Tensor) -> torch.Tensor:
        """(N,3) coordinates in [0,1]^3 of the field's cube -> (N,3) canonical points, metres."""
        A = torch.as_tensor(self.axes, dtype=unit.dtype, device=unit.device)
        c = torch.as_tensor(self.center, dtype=unit.dtype, device=unit.device)
        return c + ((unit * 2 - 1) * self.half_extent) @ A.T

    @property
    def ready(self) -> bool:
        return self._trained

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """(N,3) canonical points -> (N,) SDF, metres, NaN outside the known cube."""
        s, _, known = self.sdf_and_gradient(points, with_gradient=False)
        return np.where(known, s, np.nan)

    def sdf_and_gradient(self, points: np.ndarray, with_gradient: bool = True) -> FieldSample:
        pts = np.asarray(points, float).reshape(-1, 3)
        known = np.all(np.abs((pts - self.center) @ self.axes) <= self.half_extent, axis=1)
        sdf = np.zeros(len(pts))
        grad = np.zeros((len(pts), 3))
        if known.any():
            x = torch.as_tensor(pts[known], dtype=torch.float32, device=self.device)
            with torch.enable_grad():
                x.requires_grad_(with_gradient)
                s, _ = self._sdf_torch(x)
                if with_gradient:
                    (g,) = torch.autograd.grad(s.sum(), x)
                    grad[known] = g.detach().cpu().numpy()
            sdf[known] = s.detach().cpu().numpy()
        return FieldSample(sdf, grad, known)

    # -- training ------------------------------------------------------------------------------------------------

    @classmethod
    def fit(cls, views: list[View], cfg: NeuralFieldConfig, support: Sequence[Plane] = ()) -> NeuralObjectField:
        """Train the field on the views' rays.

        Args:
            support: planes in the canonical frame, normals pointing away from the object (egoaero.recon.support):
                a point at signed distance s > 0 beyond any of them is at least s outside the object (the object
                lies wholly on the other side). Empty: no support prior.
        """
        if not views:
            raise ValueError("the neural object field needs at least one keyframe view")
        rays = _rays(views, cfg.pixel_stride)
        obj = rays.kind == _OBJECT
        if obj.sum() < 50:
            raise ValueError(f"the keyframes hold only {int(obj.sum())} object pixels with depth (need >= 50)")
        surface = rays.observed_surface()
        axes = _natural_axes(surface, support)
        local = surface @ axes
        lo, hi = np.percentile(local, 1, axis=0), np.percentile(local, 99, axis=0)
        center = axes @ (0.5 * (lo + hi))
        half = 0.5 * float((hi - lo).max()) * (1.0 + cfg.margin) + cfg.truncation
        radius = 0.5 * float(np.median(np.linalg.norm(surface - center, axis=1)))
        field_ = cls(cfg, center, half, radius, axes)
        hull = field_._hull(views)

        def seen_past(points: np.ndarray) -> np.ndarray:
            x = torch.as_tensor(points, dtype=torch.float32, device=field_.device)
            return field_._carved(x, hull).cpu().numpy()
        normals = oriented_normals(surface, -rays.direction[obj], cfg.symmetry.normal_neighbours)
        field_.symmetry = _symmetry_prior(surface, normals, axes, seen_past, support, cfg)
        field_.tube = _tube_prior(surface, normals, seen_past, field_.symmetry, cfg.tube)
        bounds = list(support)
        if cfg.convex_bound:
            known = np.concatenate([surface, field_.completion().points])
            bounds += convex_bounds(known, support, cfg.convex_margin_mm * 1e-3, cfg.convex_points,
                                    np.random.default_rng(cfg.seed))
        field_._train(rays, bounds, hull, np.stack([v.pose for v in views]), tables=len(support))
        return field_

    def completion(self) -> VirtualSurface:
        """The priors' virtual surface (canonical frame): the symmetry's and the tube's, together."""
        parts = [p.completion for p in (self.symmetry, self.tube) if p is not None]
        return VirtualSurface(np.concatenate([p.points for p in parts]) if parts else np.zeros((0, 3)),
                              np.concatenate([p.normals for p in parts]) if parts else np.zeros((0, 3)))

    def _hull(self, views: list[View]) -> _Hull:
        """What the space tests need, all views stacked: each view's label is its object silhouette, background
        with depth, or unknown (hand, no depth, and a band of `hull_band_px` around the silhouette, so that a pose
        error of a pixel or two carves no true surface)."""
        H = max(v.depth.shape[0] for v in views)
        W = max(v.depth.shape[1] for v in views)
        depth = np.zeros((len(views), H, W), np.float32)
        label = np.full((len(views), H, W), _UNKNOWN, np.int64)  # the padding: out of the crop, unknown
        for k, v in enumerate(views):
            h, w = v.depth.shape
            hand = np.zeros_like(v.object_mask) if v.hand_mask is None else v.hand_mask
            band = cv2.dilate(v.object_mask.astype(np.uint8), np.ones((2 * self.cfg.hull_band_px + 1,) * 2,
                                                                          np.uint8)).astype(bool)
            has_depth = np.isfinite(v.depth) & (v.depth > 0)
            label[k, :h, :w][~band & ~hand & has_depth] = _BACKGROUND
            label[k, :h, :w][v.object_mask] = _OBJECT
            depth[k, :h, :w] = np.where(has_depth, v.depth, 0.0)
        T = lambda a: torch.as_tensor(np.asarray(a, np.float32), device=self.device)  # noqa: E731
        return _Hull(T([v.K for v in views]), T([v.pose[:3, :3] for v in views]), T([v.pose[:3, 3] for v in views]),
                     T(depth), torch.as_tensor(label, device=self.device))

    def _carved(self, x: torch.Tensor, hull: _Hull,
                correction: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
        """(N,) bool: points x (N,3) some view sees past — they project onto background whose depth lies behind
        them, or onto the object in front of its surface by more than the truncation (space carving by the depth
        silhouettes; a point out of a view's crop, behind a hand or without depth is unknown to that view).

        Nothing here says a point is inside: views from nearly one direction (the usual egocentric case) leave
        the visual hull unbounded behind the object, and filling it was measured to bloat the mesh."""
        tr = self.cfg.truncation
        c = torch.as_tensor(self.center, dtype=torch.float32, device=x.device)
        if correction is None:
            xk = x[None].expand(len(hull.K), -1, -1)
        else:  # the refined pose is T_k E_k^-1, E_k = the view's correction about the centre (see _train)
            xk = torch.einsum("vnj,vjk->vnk", x[None] - c - correction[1][:, None], correction[0]) + c
        q = torch.einsum("vij,vnj->vni", hull.R, xk) + hull.t[:, None]  # (V,N,3) in each camera
        z = q[..., 2]
        front = z > 1e-3
        zs = torch.where(front, z, torch.ones_like(z))
        K = hull.K
        u = torch.round(K[:, 0, 0, None] * q[..., 0] / zs + K[:, 0, 2, None]).long()
        v = torch.round(K[:, 1, 1, None] * q[..., 1] / zs + K[:, 1, 2, None]).long()
        h, w = hull.depth.shape[1:]
        seen = front & (u >= 0) & (v >= 0) & (u < w) & (v < h)
        view = torch.arange(len(K), device=x.device)[:, None]
        uc, vc = u.clamp(0, w - 1), v.clamp(0, h - 1)
        d, lab = hull.depth[view, vc, uc], hull.label[view, vc, uc]
        past = seen & (((lab == _BACKGROUND) & (z < d)) | ((lab == _OBJECT) & (d > 0) & (z < d - tr)))
        return past.any(dim=0)

    def _train(self, rays: _Rays, support: Sequence[Plane], hull: _Hull, poses: np.ndarray,
               tables: int = 0) -> None:
        """`support`: the bounding planes, the first `tables` of them the tables the object stood on."""
        cfg, dev = self.cfg, self.device
        gen = torch.Generator().manual_seed(cfg.seed)
        T = lambda a: torch.as_tensor(a, dtype=torch.float32, device=dev)  # noqa: E731
        o_all, d_all, r, kind, gray = T(rays.origin), T(rays.direction), T(rays.distance), \
            torch.as_tensor(rays.kind, device=dev), T(rays.gray)
        view = torch.as_tensor(rays.view, device=dev)
        # Only rays that reach the field's cube can say anything about it.
        c = T(self.center)
        mid = o_all + d_all * ((c - o_all) * d_all).sum(1, keepdim=True)
        near = torch.linalg.norm(mid - c, dim=1) < self.half_extent * np.sqrt(3)
        # Object rays and the rest (background, occluders) are drawn in fixed shares: a crop wide enough to
        # carve around the object holds tens of background rays per object ray.
        idx_obj = torch.nonzero(near & (kind == _OBJECT)).flatten()
        idx_rest = torch.nonzero(near & (kind != _OBJECT)).flatten()
        n_obj = int(round(cfg.object_ray_share * cfg.rays_per_step)) if len(idx_rest) else cfg.rays_per_step
        # Joint pose refinement: each view's camera-to-object transform is left-multiplied by a correction
        # E_k = (exp(omega_k) about the centre, t_k), E_k(x) = R_k (x - c) + c + t_k; the first view stays fixed
        # (it anchors the canonical frame, as the tracker's first keyframe did).
        refine = cfg.refine_poses and len(poses) > 1
        omega = torch.zeros((len(poses), 3), device=dev, requires_grad=refine)
        shift = torch.zeros((len(poses), 3), device=dev, requires_grad=refine)
        free = torch.ones((len(poses), 1), device=dev)
        free[0] = 0.0
        groups = [{"params": self.net.parameters(), "lr": cfg.learning_rate}]
        if refine:
            groups.append({"params": [omega, shift], "lr": cfg.pose_learning_rate})
        opt = torch.optim.Adam(groups)
        sched = torch.optim.lr_scheduler.LambdaLR(
            opt, lambda i: 0.05 + 0.95 * 0.5 * (1 + np.cos(np.pi * min(i / max(cfg.iterations, 1), 1.0))))
        warmup = int(cfg.pose_warmup * cfg.iterations)

        def correction() -> tuple[torch.Tensor, torch.Tensor]:
            return _so3_exp(omega * free), shift * free
        w, tr = cfg.weights, cfg.truncation
        cube = lambda n: self._cube_points(torch.rand((n, 3), generator=gen))  # noqa: E731
        planes_n = T(np.array([p.normal for p in support]).reshape(-1, 3))
        planes_d = T(np.array([p.offset for p in support], float))

        def beyond_support(x: torch.Tensor) -> torch.Tensor:
            """(..., 3) points -> (...) their largest signed distance beyond a support plane (> 0: outside)."""
            return (x @ planes_n.T + planes_d).amax(dim=-1)
        virtual = self.completion()
        if len(virtual):
            sym_x, sym_n = T(virtual.points), T(virtual.normals)
            sym_reach = None
            if cfg.prior_free_mm > 0:  # the KD-tree walk only where its samples are drawn
                sym_reach = T(_free_reach(virtual, rays.observed_surface(), cfg.prior_free_mm * 1e-3))
        else:
            sym_x = sym_n = sym_reach = None
        delta = cfg.prior_offset_mm * 1e-3
        sums: dict[str, float] = {}
        for step in range(cfg.iterations):
            pick = idx_obj[torch.randint(len(idx_obj), (n_obj,), generator=gen)]
            if n_obj < cfg.rays_per_step:
                pick = torch.cat([pick, idx_rest[torch.randint(len(idx_rest), (cfg.rays_per_step - n_obj,),
                                                               generator=gen)]])
            rot, tra = correction()
            vb = view[pick]
            ob = torch.einsum("nij,nj->ni", rot[vb], o_all[pick] - c) + c + tra[vb]
            db = torch.einsum("nij,nj->ni", rot[vb], d_all[pick])
            rb, kb, gb = r[pick], kind[pick], gray[pick]
            is_obj = kb == _OBJECT
            terms: dict[str, torch.Tensor] = {}
            # L_surf: the measured surface point reads 0; samples in the band around it have the sign of their
            # side and a magnitude at most their distance along the ray (the projective distance bounds the
            # true one from above: it is larger by 1/cos of the incidence angle).
            if is_obj.any():
                n_s = cfg.surface_samples
                off = (torch.rand((int(is_obj.sum()), n_s), generator=gen) * 2 - 1) * tr
                off[:, 0] = 0.0
                t = rb[is_obj, None] + off
                x = ob[is_obj, None] + db[is_obj, None] * t[..., None]
                s, g = self._sdf_torch(x.reshape(-1, 3))
                s = s.reshape(-1, n_s)
                side = -torch.sign(off[:, 1:])  # + in front of the surface (outside), - behind it
                band = torch.relu(-s[:, 1:] * side) ** 2 + torch.relu(s[:, 1:].abs() - off[:, 1:].abs()) ** 2
                if support:
                    # "Behind the surface is inside" fails where a ray grazing the object's lower edge passes
                    # through the table: there the support, not the band, decides.
                    beyond = beyond_support(x[:, 1:]) > 0
                    band = torch.where(beyond & (side < 0), torch.zeros_like(band), band)
                terms["surf"] = ((s[:, 0] ** 2).mean() + band.mean()) / tr**2
                # L_rgb: the grey value at the surface sample nearest the measurement.
                has = torch.isfinite(gb[is_obj])
                if has.any():
                    g0 = g.reshape(-1, n_s)[:, 0]  # the measured surface point
                    terms["rgb"] = ((g0[has] - gb[is_obj][has]) ** 2).mean()
            # L_free / L_occ: samples in front of the surface (object: beyond the band, at least the truncation
            # away; background and occluder rays: anything before the measurement, outside the object).
            n_f = cfg.free_samples
            frac = torch.rand((len(pick), n_f), generator=gen)
            end = torch.where(is_obj, rb - 2 * tr, rb - tr)
            start = torch.clamp(end - 2 * self.half_extent * np.sqrt(3), min=0.05)
            t = start[:, None] + frac * torch.clamp(end - start, min=0.0)[:, None]
            x = ob[:, None] + db[:, None] * t[..., None]
            s, _ = self._sdf_torch(x.reshape(-1, 3))
            s = s.reshape(-1, n_f)
            inside_box = torch.all(self._local(x - c).abs() <= self.half_extent, dim=2)
            hinge_obj = torch.relu(tr - s) / tr
            hinge_zero = torch.relu(-s) / tr
            for name, mask, h in (("free", is_obj[:, None] & inside_box, hinge_obj),
                                  ("free_bg", (kb == _BACKGROUND)[:, None] & inside_box, hinge_zero),
                                  ("occ", (kb == _OCCLUDER)[:, None] & inside_box, hinge_zero)):
                if mask.any():
                    terms[name] = (h[mask] ** 2).mean()
            # L_eik at random points of the cube.
            xe = cube(cfg.eikonal_points)
            xe.requires_grad_(True)
            se, _ = self._sdf_torch(xe)
            (ge,) = torch.autograd.grad(se.sum(), xe, create_graph=True)
            terms["eik"] = ((torch.linalg.norm(ge, dim=1) - 1.0) ** 2).mean()
            # Space carving at random cube points: what some keyframe sees past is outside.
            xh = cube(cfg.eikonal_points)
            with torch.no_grad():
                carved = self._carved(xh, hull, (rot.detach(), tra.detach()))
            if carved.any():
                sh, _ = self._sdf_torch(xh[carved])
                terms["hull"] = (torch.relu(-sh) / tr).pow(2).mean()
            # The cube's faces are outside: the zero level set closes inside the cube (a watertight mesh) even
            # where no ray carved the space a few keyframes never saw.
            ub = torch.rand((cfg.eikonal_points, 3), generator=gen)
            face = torch.randint(3, (cfg.eikonal_points,), generator=gen)
            side = torch.randint(2, (cfg.eikonal_points,), generator=gen).float()
            ub[torch.arange(len(ub)), face] = side
            xb = self._cube_points(ub)
            sb, _ = self._sdf_torch(xb)
            terms["bound"] = (torch.relu(tr - sb) / tr).pow(2).mean()
            if support:
                # Uniform cube points, and as many moved just beyond a random table (any bounding plane where
                # none was seen), up to twice the truncation: the underside the views never saw is where the
                # constraint has to bite.
                xs = cube(2 * cfg.eikonal_points)
                j = torch.randint(tables or len(planes_d), (cfg.eikonal_points,), generator=gen)
                under = xs[cfg.eikonal_points:]  # a view: moved in place
                lift = torch.rand(cfg.eikonal_points, generator=gen) * 2 * tr
                under -= ((under * planes_n[j]).sum(1) + planes_d[j] - lift)[:, None] * planes_n[j]
                beyond = beyond_support(xs)
                if (beyond > 0).any():
                    sp, _ = self._sdf_torch(xs[beyond > 0])
                    terms["support"] = (torch.relu(beyond[beyond > 0] - sp) / tr).pow(2).mean()
            if sym_x is not None:
                # L_sym: the symmetry's copies of the observed surface are virtual observations: on the zero
                # level set, outside along their normal and inside against it, like a measured surface point
                # and its ray (a bare zero level set let the field wrap a thin shaft's underside in a slab down
                # to the table). Canonical points: the views' pose corrections do not move them.
                j = torch.randint(len(sym_x), (cfg.rays_per_step // 4,), generator=gen)
                xs_, ns_ = sym_x[j], sym_n[j]
                ss, _ = self._sdf_torch(torch.cat([xs_, xs_ + delta * ns_, xs_ - delta * ns_]))
                target = torch.cat([torch.zeros(len(j)), torch.full((len(j),), delta),
                                    torch.full((len(j),), -delta)]).to(ss)
                terms["sym"] = ((ss - target) / tr).pow(2).mean()
                if sym_reach is not None:
                    # Out along the normal, as far as no other known surface comes near, the space is outside
                    # by at least half the distance (like the free space in front of a measured point).
                    t = delta + torch.rand(len(j), generator=gen).to(ss) * (sym_reach[j] - delta).clamp(min=0)
                    sf, _ = self._sdf_torch(xs_ + t[:, None] * ns_)
                    terms["sym_free"] = (torch.relu(0.5 * t - sf) / tr).pow(2).mean()
            weight = {"sym": w.sym, "sym_free": w.sym, "surf": w.surf, "rgb": w.rgb, "free": w.free,
                      "free_bg": w.free, "occ": w.occ, "eik": w.eik, "support": w.support, "bound": w.free,
                      "hull": w.free}
            loss = sum(weight[k] * v for k, v in terms.items())
            opt.zero_grad()
            loss.backward()  # type: ignore[union-attr]
            if step < warmup:  # the field first has to have a surface the poses can be aligned to
                omega.grad, shift.grad = None, None
            opt.step()
            sched.step()
            for k, v in terms.items():
                value = float(v.detach())
                sums[k] = 0.9 * sums.get(k, value) + 0.1 * value
        self.losses = {k: round(v, 5) for k, v in sums.items()}
        with torch.no_grad():
            rot, tra = (a.cpu().numpy().astype(float) for a in correction())
        E = np.tile(np.eye(4), (len(poses), 1, 1))
        E[:, :3, :3] = rot
        E[:, :3, 3] = self.center + tra - np.einsum("nij,j->ni", rot, self.center)
        self.view_poses = np.einsum("nij,njk->nik", poses, np.linalg.inv(E))  # T_k E_k^-1
        self._trained = True


def extract_mesh(field: NeuralObjectField, resolution: int = 96, chunk: int = 65536) -> trimesh.Trimesh | None:
    """Marching cubes on the field's zero level set over its cube, canonical frame, metres (None when the level
    set is empty; egoaero.recon.reconstruct.clean keeps its largest part)."""
    axis = np.linspace(-field.half_extent, field.half_extent, resolution)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3) @ field.axes.T \
        + field.center
    values = np.empty(len(grid))
    with torch.no_grad():
        for s0 in range(0, len(grid), chunk):
            x = torch.as_tensor(grid[s0:s0 + chunk], dtype=torch.float32, device=field.device)
            values[s0:s0 + chunk] = field._sdf_torch(x)[0].cpu().numpy()
    volume = values.reshape(resolution, resolution, resolution)
    if volume.min() >= 0 or volume.max() <= 0:
        return None
    step = axis[1] - axis[0]
    verts, faces, _, _ = marching_cubes(volume, level=0.0, spacing=(step, step, step))
    return trimesh.Trimesh((verts - field.half_extent) @ field.axes.T + field.center, faces, process=True)
