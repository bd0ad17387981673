"""Plain point-to-plane ICP, frame-to-model: the baseline peer the method must beat (`tracker.method=icp`).

This is the ICP row of BundleTrack-style evaluations, the peer issue 3 names: every frame's object surface (all
valid pixels, one voxel centroid per `model_voxel`) is aligned to one accumulated object model (a voxel-downsampled
cloud in the canonical frame) starting from a constant-velocity prediction, with nearest-neighbour pairs within
`max_correspondence`; accepted frames grow the model, whose normals are PCA normals of its own points (as Open3D's
`estimate_normals`). It has no features, no keyframe memory and no re-localization: when the object is lost it
simply resumes from its last pose, which is exactly the weakness the memory pool is measured against. The
defaults (conf/tracker `icp`) are that plain peer: no robust weights (kernel l2) and no normal gate
(max_normal_angle 180); a robust kernel and a KinectFusion-style normal gate are options.

Frames: poses are object(canonical)-to-camera, ``p_cam = T p_can``; the canonical frame is the one
`canonical_pose` defines at the first usable observation. Metres and radians throughout.

Solver: Gauss-Newton with IRLS robust weights on the point-to-plane residual
``r_i = n_i^T (T^-1 p_i - m_i)`` (p_i an observed camera point, m_i / n_i its nearest model point / normal,
canonical frame), with the left-multiplicative update ``T <- exp(dxi^) T``, ``dxi = (rho, phi)`` in the camera
frame. Written in the camera frame, with ``m_c = T m`` and ``n_c = R n``, ``r = n_c^T (p - m_c)`` and perturbing
``T`` by ``exp(dxi^)`` moves ``m_c -> m_c + rho + phi x m_c`` and ``n_c -> n_c + phi x n_c``, so to first order

    dr/drho = -n_c^T,    dr/dphi = (n_c x p)^T

(`point_to_plane_residuals`; checked against finite differences in tests/object/test_icp.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from egoaero.geometry import se3, so3
from egoaero.geometry.robust import RobustKernel
from egoaero.object.observation import ObjectObservation, canonical_pose
from egoaero.object.result import FrameResult, TrackStatus

# Voxel indices are packed into one int64 key, 21 bits per axis (offset to be non-negative): +-2^20 voxels of
# 3 mm is +-3 km around the canonical origin, far beyond any object.
_KEY_BITS = 21
_KEY_OFFSET = 1 << (_KEY_BITS - 1)


def voxel_keys(points: np.ndarray, voxel: float) -> np.ndarray:
    """(N,) int64 key of the voxel holding each of (N,3) points (metres; voxel edge `voxel`, metres)."""
    ijk = np.floor(points / voxel).astype(np.int64) + _KEY_OFFSET
    return (ijk[:, 0] << (2 * _KEY_BITS)) | (ijk[:, 1] << _KEY_BITS) | ijk[:, 2]


@dataclass(frozen=True)
class IcpConfig:
    """Settings of the ICP baseline; the defaults live here (a config section for `tracker.method=icp` maps onto
    these fields by name)."""

    max_correspondence: float = 0.015   # metres: pairs farther apart (canonical frame) are not matched
    iterations: int = 20                # Gauss-Newton iterations per frame at most
    convergence: float = 1e-4           # metres: stop when a step moves the observed points less than this (RMS)
    model_voxel: float = 0.003          # metres: the model keeps one point per voxel of this size
    normal_radius: float = 0.003        # metres: half-baseline of the frame's image-space normals (frame_surface)
    pca_normal_radius: float = 0.01     # metres: PCA normal neighbourhood of the model (icp_open3d: of both clouds)
    max_normal_angle: float = 180.0     # degrees: pairs whose normals differ more are not matched (180 = off)
    max_model_points: int = 20000       # the model stops growing here (bounded memory and KD-tree cost)
    model_rebuild_every: int = 1        # frames: rebuild the KD-tree at most this often while the model grows
    min_points: int = 50                # fewer sampled points than this: LOST
    kernel: str = "l2"                  # egoaero.geometry.robust kernel name (l2: plain least squares)
    kernel_scale: float = 0.005         # metres, scale of the robust kernel
    min_inlier_ratio: float = 0.3       # share of the frame's surface points matched at the end; below: REJECTED

    def __post_init__(self) -> None:
        RobustKernel(self.kernel, self.kernel_scale)  # raises ValueError on an unknown name or bad scale
        for name in ("max_correspondence", "convergence", "model_voxel", "normal_radius", "pca_normal_radius"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"IcpConfig.{name} must be a positive number, got {value!r}")
        for name in ("iterations", "max_model_points", "model_rebuild_every", "min_points"):
            if getattr(self, name) < 1:
                raise ValueError(f"IcpConfig.{name} must be >= 1, got {getattr(self, name)!r}")
        if not 0.0 < self.max_normal_angle <= 180.0:
            raise ValueError(f"IcpConfig.max_normal_angle must be in (0, 180] degrees, got {self.max_normal_angle!r}")
        if not 0.0 <= self.min_inlier_ratio <= 1.0:
            raise ValueError(f"IcpConfig.min_inlier_ratio must be in [0, 1], got {self.min_inlier_ratio!r}")


def point_to_plane_residuals(T: np.ndarray, points_cam: np.ndarray, model_points: np.ndarray,
                             model_normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Point-to-plane residuals of matched pairs and their Jacobian w.r.t. a left update ``exp(dxi^) T``.

    Args:
        T: (4,4) object(canonical)-to-camera pose.
        points_cam: (N,3) observed points, camera frame, metres.
        model_points: (N,3) matched model points, canonical frame, metres.
        model_normals: (N,3) their unit normals, canonical frame.

    Returns:
        r: (N,) residuals ``n^T (T^-1 p - m)``, metres.
        J: (N,6) ``dr/d(rho, phi)`` at dxi = 0 (rho in the camera frame, metres; phi radians).
    """
    R, t = T[:3, :3], T[:3, 3]
    n_c = model_normals @ R.T
    m_c = model_points @ R.T + t
    r = np.einsum("ij,ij->i", n_c, points_cam - m_c)
    J = np.empty((len(r), 6))
    J[:, :3] = -n_c
    J[:, 3:] = np.cross(n_c, points_cam)
    return r, J


@dataclass
class IcpFit:
    """Outcome of one frame's alignment.

    Attributes:
        pose: (4,4) object(canonical)-to-camera at the solution.
        residual_mm: robust (IRLS-weighted) RMS point-to-plane residual of the inliers, millimetres.
        inlier_ratio: matched points / aligned points at the solution, 0-1.
        iterations: Gauss-Newton steps taken.
    """

    pose: np.ndarray
    residual_mm: float
    inlier_ratio: float
    iterations: int


class VoxelModel:
    """The accumulated object model: at most one point (with its normal) per voxel, canonical frame.

    The first point to land in a voxel stays; later ones in the same voxel are dropped, so the model grows only
    where new surface appears. Appending never reorders, so a KD-tree built on a prefix stays valid for it.
    """

    def __init__(self, voxel: float, capacity: int) -> None:
        self.voxel = voxel
        self.capacity = capacity
        self._points = np.empty((capacity, 3))
        self._normals = np.empty((capacity, 3))
        self._keys = np.empty(0, np.int64)  # sorted keys of occupied voxels
        self.size = 0

    @property
    def points(self) -> np.ndarray:
        """(M,3) model points, canonical frame, metres (a view)."""
        return self._points[: self.size]

    @property
    def normals(self) -> np.ndarray:
        """(M,3) unit normal each point arrived with (its frame's image-space normal), canonical frame (a view):
        the orientation of IcpTracker's PCA normals, which are the ones ICP matches against."""
        return self._normals[: self.size]

    def add(self, points: np.ndarray, normals: np.ndarray) -> int:
        """Add points to empty voxels; returns how many were added.

        Args:
            points: (N,3) canonical-frame points, metres.
            normals: (N,3) their unit normals, canonical frame.
        """
        room = self.capacity - self.size
        if room <= 0 or len(points) == 0:
            return 0
        keys, first = np.unique(voxel_keys(points, self.voxel), return_index=True)
        pos = np.searchsorted(self._keys, keys)
        taken = np.zeros(len(keys), bool)
        inside = pos < len(self._keys)
        taken[inside] = self._keys[pos[inside]] == keys[inside]
        fresh = np.flatnonzero(~taken)[:room]
        if fresh.size == 0:
            return 0
        src = first[fresh]
        self._points[self.size : self.size + fresh.size] = points[src]
        self._normals[self.size : self.size + fresh.size] = normals[src]
        self._keys = np.insert(self._keys, pos[fresh], keys[fresh])
        self.size += fresh.size
        return int(fresh.size)


@dataclass
class FrameSurface:
    """One frame's object surface, camera frame (see `frame_surface`).

    Attributes:
        points: (M,3) voxel centroids of the valid object pixels, metres.
        normals: (M,3) unit normals of the voxels, facing the camera.
    """

    points: np.ndarray
    normals: np.ndarray


def _wide_normals(points: np.ndarray, valid: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Normals of a point map by central differences `step` pixels wide.

    Args:
        points: (h,w,3) camera-frame points, metres.
        valid: (h,w) bool, pixels whose point is on the object.
        step: half-baseline, pixels.

    Returns:
        normals: (h,w,3) unit normals facing the camera (zeros where not ok).
        ok: (h,w) bool, the pixel and its four neighbours `step` away are valid.
    """
    h, w = valid.shape
    s = step
    normals = np.zeros((h, w, 3))
    ok = np.zeros((h, w), bool)
    if h <= 2 * s or w <= 2 * s:
        return normals, ok
    dx = points[s:-s, 2 * s:] - points[s:-s, : -2 * s]
    dy = points[2 * s:, s:-s] - points[: -2 * s, s:-s]
    # Same orientation as egoaero.geometry.camera.normal_map: facing the camera.
    n = np.cross(dy, dx)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    ok[s:-s, s:-s] = (valid[s:-s, s:-s] & valid[s:-s, 2 * s:] & valid[s:-s, : -2 * s] & valid[2 * s:, s:-s]
                      & valid[: -2 * s, s:-s] & (norm[..., 0] > 0))
    normals[s:-s, s:-s] = n / np.maximum(norm, 1e-12)
    return normals, ok


def frame_surface(obs: ObjectObservation, voxel: float, normal_radius: float) -> FrameSurface:
    """The frame's object surface as voxel centroids with smoothed normals: what is aligned and what the model
    grows from; the normals orient the model's PCA normals and are what the optional normal gate compares.

    Every valid pixel counts, not just the sample, so the model is dense where the frame saw the object. Averaging
    the ~(voxel / pixel footprint)^2 pixels of a voxel removes most depth noise. The observation's normals are
    one-pixel central differences, which a millimetre of depth noise at 0.4 m turns to noise; here the differences
    span `normal_radius` each side (then are averaged per voxel), so they blur only that far across an edge.

    Args:
        obs: the frame's (non-empty) observation.
        voxel: voxel edge, metres.
        normal_radius: half-baseline of the normal differences, metres (converted to pixels at the median depth).
    """
    flat_valid = np.flatnonzero(obs.valid.ravel())
    P = obs.points.astype(float)
    p = P.reshape(-1, 3)[flat_valid]
    keys, inverse, counts = np.unique(voxel_keys(p, voxel), return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)

    def voxel_sum(values: np.ndarray) -> np.ndarray:  # (V,3) per-voxel sums; bincount is far faster than add.at
        return np.stack([np.bincount(inverse, weights=values[:, a], minlength=len(keys)) for a in range(3)], 1)

    centroids = voxel_sum(p) / counts[:, None]
    step = max(1, int(round(normal_radius * obs.K[0, 0] / np.median(p[:, 2]))))
    wide, wide_ok = _wide_normals(P, obs.valid, step)
    ok = wide_ok.ravel()[flat_valid]
    # Pixels within `step` of the region's border have no wide normal; their own normal counts only where a voxel
    # has nothing better (tiny weight).
    per_pixel = np.where(ok[:, None], wide.reshape(-1, 3)[flat_valid],
                         1e-3 * obs.normals.reshape(-1, 3)[flat_valid].astype(float))
    normals = voxel_sum(per_pixel)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    return FrameSurface(centroids, normals)


def pca_normals(points: np.ndarray, tree: cKDTree, radius: float, oriented: np.ndarray, max_nn: int = 30,
                min_nn: int = 5) -> np.ndarray:
    """(N,3) unit PCA normals of a cloud: the least-variance axis of each point's up to `max_nn` neighbours within
    `radius` (metres), the normal Open3D's `estimate_normals` gives; flipped to agree with `oriented` (N,3), whose
    normal is kept where fewer than `min_nn` neighbours are in reach. Written out because it is 10 lines of numpy
    on the KD-tree ICP builds anyway, where Open3D would be a 400 MB dependency of a baseline.

    A model grown from single views carries each view's image-space normals, which a spin about a symmetry axis
    leaves almost unchanged at the voxels it keeps; normals fitted to the accumulated points see the shape as the
    views together show it (on the rendered clean set: ADD-S AUC 95 instead of 85 for the plain peer)."""
    dist, idx = tree.query(points, k=min(max_nn, len(points)), distance_upper_bound=radius)
    dist, idx = dist.reshape(len(points), -1), idx.reshape(len(points), -1)
    ok = np.isfinite(dist)
    nb = points[np.where(ok, idx, np.arange(len(points))[:, None])]
    count = ok.sum(axis=1)
    mean = np.einsum("nk,nka->na", ok, nb) / count[:, None]
    d = (nb - mean[:, None]) * ok[..., None]
    normals = np.linalg.eigh(np.einsum("nka,nkb->nab", d, d))[1][:, :, 0]
    normals *= np.where(np.einsum("na,na->n", normals, oriented) < 0, -1.0, 1.0)[:, None]
    return np.where((count >= min_nn)[:, None], normals, oriented)


def _orthonormal(T: np.ndarray) -> np.ndarray:
    """(4,4) copy of a pose with its rotation projected back onto SO(3).

    Without this the prediction ``T_{t-1} T_{t-2}^-1 T_{t-1}`` (inverse via R^T) compounds rounding: a rotation's
    scale error e grows as e_t = 2 e_{t-1} + e_{t-2}, from 1e-16 to a visibly wrong prediction in ~40 frames.
    """
    T = np.array(T, dtype=float)
    T[:3, :3] = so3.project_to_so3(T[:3, :3])
    return T


class ConstantVelocity:
    """The ICP baselines' motion prior: the last two accepted object(canonical)-to-camera poses and the
    constant-velocity prediction from them."""

    def __init__(self) -> None:
        self.history: list[tuple[int, np.ndarray]] = []  # (frame index, (4,4) pose); [-1] is the newest

    @property
    def last(self) -> np.ndarray | None:
        return self.history[-1][1].copy() if self.history else None

    def accept(self, index: int, T: np.ndarray) -> np.ndarray:
        """Record frame `index`'s accepted pose; returns it orthonormalized."""
        T = _orthonormal(T)
        self.history = [*self.history[-1:], (index, T)]
        return T

    def predict(self, index: int) -> np.ndarray:
        """(4,4) predicted pose of frame `index`.

        Constant velocity on the left (camera frame): the last step ``delta = T_{t-1} T_{t-2}^-1`` maps the
        object's camera-frame pose at t-2 to t-1, so repeating it gives ``delta T_{t-1}``. Only when the last two
        accepted frames are t-1 and t-2: after a lost or rejected frame the step is unknown and the prediction is
        the last pose (zero velocity); the baselines do not re-localize.
        """
        i1, T1 = self.history[-1]
        if len(self.history) >= 2 and i1 == index - 1 and self.history[-2][0] == index - 2:
            return _orthonormal((T1 @ se3.inverse(self.history[-2][1])) @ T1)
        return T1.copy()


class IcpTracker:
    """Frame-to-model point-to-plane ICP with constant-velocity prediction.

    Call `track` once per frame, in order. The tracker holds the canonical model, the last accepted pose and the
    pose before it (for the velocity); nothing per frame beyond that, so memory is bounded by the model.
    """

    def __init__(self, cfg: IcpConfig) -> None:
        self.cfg = cfg
        self.kernel = RobustKernel(cfg.kernel, cfg.kernel_scale)
        self.model = VoxelModel(cfg.model_voxel, cfg.max_model_points)
        self._tree: cKDTree | None = None
        self._tree_size = 0              # model points the KD-tree indexes (a prefix of the model)
        self._frames_since_rebuild = 0
        self._cos_normal = float(np.cos(np.deg2rad(cfg.max_normal_angle)))
        self._normals = np.zeros((0, 3))  # (M,3) PCA normals of the model points the KD-tree indexes, canonical
        self.motion = ConstantVelocity()

    @property
    def initialized(self) -> bool:
        return self.model.size > 0

    @property
    def pose(self) -> np.ndarray | None:
        """(4,4) last accepted object(canonical)-to-camera pose, or None before initialization."""
        return self.motion.last

    def track(self, obs: ObjectObservation) -> FrameResult:
        """Estimate frame `obs.index`'s object(canonical)-to-camera pose.

        Returns INITIALIZED on the first usable frame, then TRACKED; LOST (no pose) for an empty or tiny
        observation; REJECTED (no pose, tracker state unchanged) when too few points match the model.
        """
        cfg = self.cfg
        if obs.empty or obs.sample.size < cfg.min_points:
            return FrameResult(None, TrackStatus.LOST)
        surface = frame_surface(obs, cfg.model_voxel, cfg.normal_radius)
        if not self.initialized:
            T = canonical_pose(obs)
            self._accept(obs.index, T, surface)
            return FrameResult(T.copy(), TrackStatus.INITIALIZED, 0.0, 1.0, 1.0)
        fit = self.align(surface.points, self.motion.predict(obs.index), surface.normals)
        if not np.isfinite(fit.inlier_ratio) or fit.inlier_ratio < cfg.min_inlier_ratio:
            return FrameResult(None, TrackStatus.REJECTED, fit.residual_mm, fit.inlier_ratio, 0.0)
        self._accept(obs.index, fit.pose, surface)
        return FrameResult(fit.pose.copy(), TrackStatus.TRACKED, fit.residual_mm, fit.inlier_ratio,
                           fit.inlier_ratio)

    def _accept(self, index: int, T: np.ndarray, surface: FrameSurface) -> None:
        """Record the accepted pose of frame `index` and grow the model with the frame's surface."""
        T = self.motion.accept(index, T)
        R, t = T[:3, :3], T[:3, 3]
        # Row-vector form of T^-1 p = R^T (p - t) and R^T n.
        self.model.add((surface.points - t) @ R, surface.normals @ R)
        self._frames_since_rebuild += 1
        if self.model.size != self._tree_size and (
            self._tree is None or self._frames_since_rebuild >= self.cfg.model_rebuild_every
        ):
            # Unbalanced, non-compact trees build several times faster and query about as fast at this size.
            self._tree = cKDTree(self.model.points.copy(), balanced_tree=False, compact_nodes=False)
            self._tree_size = self.model.size
            self._frames_since_rebuild = 0
            self._normals = pca_normals(self.model.points, self._tree, self.cfg.pca_normal_radius,
                                        self.model.normals)

    def _match(self, points_cam: np.ndarray, normals_cam: np.ndarray | None,
               T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest model point of each observed point mapped to the canonical frame, gated by distance and,
        given normals, by normal agreement (a point near an edge of the model must not pull on the other face).

        Args:
            points_cam: (N,3) camera-frame points, metres.
            normals_cam: (N,3) their unit camera-frame normals, or None (no normal gate).
            T: (4,4) object-to-camera pose.

        Returns:
            ok: (N,) bool, the point has a match.
            idx: (K,) model indices of the matches (K = ok.sum()).
        """
        R = T[:3, :3]
        q = (points_cam - T[:3, 3]) @ R
        dist, idx = self._tree.query(q, k=1, distance_upper_bound=self.cfg.max_correspondence)
        ok = np.isfinite(dist)
        if normals_cam is not None and self._cos_normal > -1.0:
            cos = np.einsum("ij,ij->i", normals_cam[ok] @ R, self._normals[idx[ok]])
            ok[ok] = cos >= self._cos_normal
        return ok, idx[ok]

    def align(self, points_cam: np.ndarray, T_init: np.ndarray, normals_cam: np.ndarray | None = None) -> IcpFit:
        """Point-to-plane ICP of camera-frame points against the model, from `T_init`.

        Args:
            points_cam: (N,3) observed points, camera frame, metres.
            T_init: (4,4) initial object(canonical)-to-camera pose.
            normals_cam: (N,3) unit camera-frame normals of the points for the normal gate, or None.

        Returns:
            The fit at the last iterate (residual and inlier ratio re-measured there).
        """
        if self._tree is None:
            raise RuntimeError("IcpTracker.align needs a model: track an initial frame first")
        cfg = self.cfg
        mp, mn = self.model.points[: self._tree_size], self._normals
        T = np.array(T_init, dtype=float)
        steps = 0
        for steps in range(1, cfg.iterations + 1):
            ok, idx = self._match(points_cam, normals_cam, T)
            if idx.size < 6:  # fewer pairs than unknowns: no step is determined
                break
            r, J = point_to_plane_residuals(T, points_cam[ok], mp[idx], mn[idx])
            w = self.kernel.weight(r)
            Jw = J * w[:, None]
            H = Jw.T @ J
            g = Jw.T @ r
            # A whisker of damping keeps the solve defined when a flat patch leaves directions unconstrained.
            H[np.diag_indices(6)] += 1e-9 * max(np.trace(H), 1e-12)
            dxi = -np.linalg.solve(H, g)
            T = se3.apply_update(T, dxi)
            # How far the step moves the points themselves: |rho| and |phi| separately would mix the object's
            # motion with the lever arm to the camera origin (a 1 mrad turn there is 0.4 mm of rho at 0.4 m).
            moved = dxi[:3] + np.cross(dxi[3:], points_cam)
            if np.sqrt(np.mean(np.einsum("ij,ij->i", moved, moved))) < cfg.convergence:
                break
        ok, idx = self._match(points_cam, normals_cam, T)
        if idx.size == 0:
            return IcpFit(T, float("nan"), 0.0, steps)
        r, _ = point_to_plane_residuals(T, points_cam[ok], mp[idx], mn[idx])
        w = self.kernel.weight(r)
        rms = float(np.sqrt(np.sum(w * r**2) / max(np.sum(w), 1e-12)))
        return IcpFit(T, 1e3 * rms, float(ok.mean()), steps)
