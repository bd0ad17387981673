"""The local pose graph over {t} ∪ K_t (paper, appendix "Keyframe Memory-pool Pose Optimization").

    min_{T_i}  Σ_(i,j) [λ_f E_feat(i,j) + λ_g E_geo(i,j)] + Σ_i [λ_s E_sdf(i) + λ_m E_mask(i) + λ_p E_pose(i)]

T_i are object(canonical)-to-camera poses, updated left-multiplicatively T_i <- exp(δξ_i^) T_i (δξ = (ρ, φ)).
Written by hand because no library offers these five residuals over RGB-D crops; Gauss-Newton with IRLS robust
weights on a handful of 6-DoF nodes is a few small dense solves. All residual rows of a term are stacked over
every edge so one iteration is a fixed number of numpy calls, whatever K is.

Each residual is divided by its robust-kernel scale (so kernels act in units of that scale, given in mm, px or
degrees in the config), and each term's sum by its number of rows, so the λ weigh terms, not point counts.

Frames: p are camera-frame points (metres), x = T^-1 p canonical-frame points. The paper writes the E_geo
association as T_j^-1 T_i p; with object-to-camera poses the point of frame i seen from camera j is T_j T_i^-1 p,
which is what is implemented.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from egoaero.geometry import se3, so3
from egoaero.geometry.robust import RobustKernel
from egoaero.object.field import ObjectField
from egoaero.object.observation import ObjectObservation


@dataclass(frozen=True)
class TermWeights:
    """λ_f, λ_g, λ_s, λ_m, λ_p."""

    feat: float = 1.0
    geo: float = 1.0
    sdf: float = 0.5
    mask: float = 0.05
    # The dense terms are normalised by their row count; E_pose is not. At 0.01 the prior barely held the
    # directions the dense terms cannot see (a symmetric object's spin), which then drifted with model noise;
    # 0.03 measured better on rotation and ADD-S alike (bench/track_object.py, clean and --hard).
    pose: float = 0.03


@dataclass(frozen=True)
class PoseGraphConfig:
    """conf/tracker/default.yaml `pose_graph`."""

    weights: TermWeights = field(default_factory=TermWeights)
    kernel: str = "huber"
    feat_scale_mm: float = 5.0
    geo_scale_mm: float = 3.0
    sdf_scale_mm: float = 3.0
    mask_scale_px: float = 3.0
    pose_scale_mm: float = 10.0    # E_pose: translation part of log(T̄^-1 T) divided by this
    pose_scale_deg: float = 5.0    # E_pose: rotation part divided by this
    geo_gate_mm: float = 20.0      # projective association: farther pairs are not the same surface (BundleTrack 1-2 cm)
    geo_normal_deg: float = 45.0   # ... nor pairs whose normals disagree (BundleTrack 20-45 deg)
    iterations: int = 6
    memory_stride: int = 2         # E_geo between two memory frames uses every n-th sampled point
    damping: float = 1e-4          # Levenberg-style diagonal damping of the (Jacobi-scaled) normal equations
    # Without a feature consensus a frame's rotation rests on the dense terms alone, which about a (nearly)
    # symmetric shape's axes fit depth noise and the field's own errors; each frame's fit is the next one's
    # start, so a textureless ball standing still turned 8 deg in 30 frames. For a resting object (the tracker's
    # gates.rest_mm) the start's rotation is then held this many times firmer.
    featureless_rotation_prior: float = 30.0
    max_step_deg: float = 10.0     # per-iteration step clamp: guards Gauss-Newton against a bad linearisation
    max_step_mm: float = 20.0
    stop_deg: float = 0.01
    stop_mm: float = 0.01


@dataclass
class GraphNode:
    """One frame in the local pose graph.

    Attributes:
        obs: the frame's object observation (crop).
        pose: (4,4) object-to-camera initial pose: the coarse pose T̃_t for the current frame, T_k^old for memory.
        fixed: the node's pose is held constant (the frame defining the canonical frame).
        rotation_prior: factor on the weight of E_pose's rotation rows for this node (how much firmer its
            initial rotation is held than λ_p says).
    """

    obs: ObjectObservation
    pose: np.ndarray
    fixed: bool = False
    rotation_prior: float = 1.0


@dataclass
class FeatureEdge:
    """Correspondences C_ij: (P,3) camera-frame points of node i and (P,3) of node j, metres."""

    i: int
    j: int
    points_i: np.ndarray
    points_j: np.ndarray


@dataclass
class GraphSolution:
    """Optimised (N,4,4) object-to-camera poses and how well the current frame (node 0) fits at the solution."""

    poses: np.ndarray
    iterations: int
    cost: float
    geo_rms_mm: float        # current frame: robust RMS point-to-plane residual against the memory frames, mm (NaN: none)
    geo_support: float       # current frame: fraction of its points some memory frame confirms (associated, < 2 scales)
    field_known: float       # current frame: fraction of its points where the field is known (0 without a field)
    field_inliers: float     # ... and the fraction of those within 2 SDF scales of the surface


@dataclass
class _Rows:
    """Stacked scalar residual rows of one term, already multiplied by sqrt(IRLS weight): r (M,), Jacobians
    Ja (M,6) on nodes a (M,) and, for pair terms, Jb (M,6) on nodes b (M,)."""

    r: np.ndarray
    Ja: np.ndarray
    a: np.ndarray
    Jb: np.ndarray | None = None
    b: np.ndarray | None = None


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (M,3) arrays (np.cross's axis handling costs more than the products at these sizes)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _canonical_jacobian(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """d(T^-1 p)/dδξ for T <- exp(δξ^) T: (M,3,6) = R^T [-I, [p]_x] with R (M,3,3), p (M,3) camera frame."""
    M = p.shape[0]
    A = np.zeros((M, 3, 6))
    A[:, :, :3] = -np.eye(3)
    A[:, :, 3:] = so3.hat(p)
    return np.einsum("mji,mjk->mik", R, A)


class _Atlas:
    """The nodes' crops flattened into one array each, so a stacked lookup is one gather."""

    def __init__(self, nodes: list[GraphNode]) -> None:
        sizes = [n.obs.valid.size for n in nodes]
        self.offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        self.height = np.array([n.obs.valid.shape[0] for n in nodes])
        self.width = np.array([n.obs.valid.shape[1] for n in nodes])
        K = np.stack([n.obs.K for n in nodes])
        # Per-node intrinsics as flat arrays: a per-row gather of (3,3) matrices costs more than the projection.
        self.fx, self.fy, self.cx, self.cy = K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2]
        flat = [n.obs.flat_points_and_normals() for n in nodes]
        self.points = np.concatenate([f[0] for f in flat])
        self.normals = np.concatenate([f[1] for f in flat])
        self.valid = np.concatenate([n.obs.valid.ravel() for n in nodes])
        self.empty = np.array([n.obs.empty for n in nodes])
        self._nodes = nodes
        self._silhouette: tuple[np.ndarray, np.ndarray] | None = None

    def silhouette(self) -> tuple[np.ndarray, np.ndarray]:
        """The nodes' silhouette distances (ObjectObservation.silhouette) flattened like the crops: (S,) float32
        pixels and (S,2) gradient."""
        if self._silhouette is None:
            self._silhouette = (np.concatenate([n.obs.silhouette[0].ravel() for n in self._nodes]),
                                np.concatenate([n.obs.silhouette[1].reshape(-1, 2) for n in self._nodes]))
        return self._silhouette

    def pixel(self, node: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project camera-frame points q (M,3) of `node` (M,) into that node's crop.

        Returns (M,) float u, v (crop pixels) and (M,) bool inside the crop and in front of the camera."""
        z = q[:, 2]
        front = z > 1e-6
        zs = np.where(front, z, 1.0)
        u = self.fx[node] * q[:, 0] / zs + self.cx[node]
        v = self.fy[node] * q[:, 1] / zs + self.cy[node]
        inside = front & (u >= 0) & (v >= 0) & (u <= self.width[node] - 1) & (v <= self.height[node] - 1)
        return u, v, inside

    def flat_index(self, node: np.ndarray, u: np.ndarray, v: np.ndarray, inside: np.ndarray) -> np.ndarray:
        col = np.where(inside, np.round(u), 0).astype(np.int64)
        row = np.where(inside, np.round(v), 0).astype(np.int64)
        return self.offset[node] + row * self.width[node] + col


class PoseGraph:
    """Gauss-Newton over the local graph's node poses with the paper's five terms."""

    def __init__(self, cfg: PoseGraphConfig) -> None:
        self.cfg = cfg
        self._kernel = RobustKernel(cfg.kernel, 1.0)

    def optimize(self, nodes: list[GraphNode], edges: list[FeatureEdge], geo_pairs: list[tuple[int, int]],
                 field: ObjectField | None, model_points: np.ndarray | None) -> GraphSolution:
        """Jointly refine the nodes' poses.

        Args:
            nodes: graph vertices; their `pose` is both the initial value and the E_pose anchor T̄_i.
            edges: feature correspondences between node pairs (E_feat).
            geo_pairs: directed (i, j) pairs: node i's sampled points associated in node j's depth (E_geo).
            field: the current object field in the canonical frame (E_sdf) or None / not ready.
            model_points: (P,3) canonical-frame surface points of the current object model (E_mask) or None.
        """
        cfg = self.cfg
        N = len(nodes)
        poses = np.stack([n.pose for n in nodes]).astype(float)
        anchors = poses.copy()
        firm = np.array([n.rotation_prior for n in nodes], float)
        free = np.array([not n.fixed for n in nodes])
        atlas = _Atlas(nodes)
        sampled = [n.obs.sampled_points() for n in nodes]
        sampled_n = [n.obs.sampled_normals() for n in nodes]
        # The unary terms cannot move a fixed node: its rows would only cost time.
        free_sampled = [s if f else s[:0] for s, f in zip(sampled, free)]
        geo = self._geo_rows_setup(geo_pairs, sampled, sampled_n)
        geo_current = self._geo_rows_setup([(i, j) for i, j in geo_pairs if i == 0], sampled, sampled_n)
        feat = self._feat_setup(edges)
        use_sdf = field is not None and field.ready and cfg.weights.sdf > 0
        use_mask = model_points is not None and len(model_points) > 0 and cfg.weights.mask > 0
        it = 0
        cost = float("nan")
        for it in range(1, cfg.iterations + 1):
            H = np.zeros((6 * N, 6 * N))
            g = np.zeros(6 * N)
            cost = 0.0
            terms = [(cfg.weights.feat, self._feat_rows(poses, feat)),
                     (cfg.weights.geo, self._geo_rows(poses, atlas, geo)[0]),
                     (cfg.weights.sdf, self._sdf_rows(poses, free_sampled, field) if use_sdf else None),
                     (cfg.weights.mask, self._mask_rows(poses, atlas, model_points, free) if use_mask else None)]
            for lam, rows in terms:
                if rows is not None and rows.r.size:
                    cost += self._accumulate(H, g, rows, lam / rows.r.size)
            cost += self._accumulate(H, g, self._pose_rows(poses, anchors, firm), cfg.weights.pose)
            idx = np.flatnonzero(np.repeat(free, 6))
            if idx.size == 0:
                break
            step = self._solve(H[np.ix_(idx, idx)], g[idx])
            if step is None:
                break
            dxi = np.zeros(6 * N)
            dxi[idx] = step
            dxi = dxi.reshape(N, 6)
            dxi = self._clamp(dxi)
            poses = se3.apply_update(poses, dxi)
            if (np.degrees(np.linalg.norm(dxi[:, 3:], axis=1)).max() < cfg.stop_deg
                    and 1e3 * np.linalg.norm(dxi[:, :3], axis=1).max() < cfg.stop_mm):
                break
        return self._diagnose(poses, atlas, geo_current, sampled, field if use_sdf else None, N, it, cost)

    # -- residual terms ------------------------------------------------------------------------------------------

    @staticmethod
    def _feat_setup(edges: list[FeatureEdge]) -> dict[str, np.ndarray]:
        edges = [e for e in edges if len(e.points_i)]
        if not edges:
            return {}
        return {"i": np.concatenate([np.full(len(e.points_i), e.i) for e in edges]),
                "j": np.concatenate([np.full(len(e.points_i), e.j) for e in edges]),
                "pi": np.concatenate([e.points_i for e in edges]),
                "pj": np.concatenate([e.points_j for e in edges])}

    def _feat_rows(self, poses: np.ndarray, feat: dict[str, np.ndarray]) -> _Rows | None:
        """E_feat: ρ(||T_i^-1 p_i - T_j^-1 p_j||) per correspondence, three rows sharing one robust weight."""
        if not feat:
            return None
        i, j, pi, pj = feat["i"], feat["j"], feat["pi"], feat["pj"]
        inv = se3.inverse(poses)
        xi = np.einsum("mab,mb->ma", inv[i, :3, :3], pi) + inv[i, :3, 3]
        xj = np.einsum("mab,mb->ma", inv[j, :3, :3], pj) + inv[j, :3, 3]
        scale = self.cfg.feat_scale_mm * 1e-3
        r = (xi - xj) / scale
        Ji = _canonical_jacobian(poses[i, :3, :3], pi) / scale
        Jj = -_canonical_jacobian(poses[j, :3, :3], pj) / scale
        sw = np.repeat(np.sqrt(self._kernel.weight(np.linalg.norm(r, axis=1))), 3)
        return _Rows(r.ravel() * sw, Ji.reshape(-1, 6) * sw[:, None], np.repeat(i, 3),
                     Jj.reshape(-1, 6) * sw[:, None], np.repeat(j, 3))

    def _geo_rows_setup(self, pairs: list[tuple[int, int]], sampled: list[np.ndarray],
                        sampled_n: list[np.ndarray]) -> dict[str, np.ndarray]:
        """Stack the directed pairs' source points. Pairs between memory frames (neither is node 0) use every
        `memory_stride`-th point: their poses were already refined together, they need less evidence."""
        pairs = [(i, j) for i, j in pairs if len(sampled[i])]
        if not pairs:
            return {}
        stride = [1 if 0 in (i, j) else self.cfg.memory_stride for i, j in pairs]
        pts = [sampled[i][::k] for (i, _), k in zip(pairs, stride)]
        nrm = [sampled_n[i][::k] for (i, _), k in zip(pairs, stride)]
        bounds = np.cumsum([0] + [len(p) for p in pts])
        return {"i": np.concatenate([np.full(len(p), i) for (i, _), p in zip(pairs, pts)]),
                "j": np.concatenate([np.full(len(p), j) for (_, j), p in zip(pairs, pts)]),
                "p": np.concatenate(pts), "n": np.concatenate(nrm),
                "segments": np.array([(i, j, s0, s1) for (i, j), s0, s1 in zip(pairs, bounds[:-1], bounds[1:])])}

    def _geo_rows(self, poses: np.ndarray, atlas: _Atlas, geo: dict[str, np.ndarray]
                  ) -> tuple[_Rows | None, np.ndarray | None, np.ndarray | None]:
        """E_geo: ρ(|n̂^T (T_j T_i^-1 p - p̂)|), p̂/n̂ the projective association of p in frame j's depth.

        Also returns the raw residuals (metres) and the association mask, for the diagnostics."""
        if not geo:
            return None, None, None
        cfg = self.cfg
        i, j, p, n = geo["i"], geo["j"], geo["p"], geo["n"]
        rel = poses[None] @ se3.inverse(poses)[:, None]  # rel[i, j] = T_j T_i^-1: camera i -> camera j
        q, n_q = np.empty_like(p), np.empty_like(n)
        for a, b, s0, s1 in geo["segments"]:  # one small product per pair beats a per-row gather of rotations
            R = rel[a, b, :3, :3]
            q[s0:s1] = p[s0:s1] @ R.T + rel[a, b, :3, 3]
            n_q[s0:s1] = n[s0:s1] @ R.T
        u, v, inside = atlas.pixel(j, q)
        flat = atlas.flat_index(j, u, v, inside)
        ok = inside & atlas.valid[flat]
        p_hat = atlas.points.take(flat, axis=0)
        n_hat = atlas.normals.take(flat, axis=0)
        diff = q - p_hat
        ok &= np.einsum("ma,ma->m", diff, diff) < (cfg.geo_gate_mm * 1e-3) ** 2
        ok &= np.einsum("ma,ma->m", n_q, n_hat) > np.cos(np.radians(cfg.geo_normal_deg))
        raw = np.einsum("ma,ma->m", n_hat, diff)
        if not ok.any():
            return None, raw, ok
        scale = cfg.geo_scale_mm * 1e-3
        keep = np.flatnonzero(ok)
        r = raw[keep] / scale
        nh, pk, qk = n_hat.take(keep, axis=0), p.take(keep, axis=0), q.take(keep, axis=0)
        # With m = (T_j T_i^-1 rotation)^T n̂:  dr/dδξ_i = [-m, m x p] and dr/dδξ_j = [n̂, q x n̂].
        m = np.empty_like(n_hat)
        for a, b, s0, s1 in geo["segments"]:
            m[s0:s1] = n_hat[s0:s1] @ rel[a, b, :3, :3]
        m = m.take(keep, axis=0)
        Ji = np.concatenate([-m, _cross(m, pk)], axis=1) / scale
        Jj = np.concatenate([nh, _cross(qk, nh)], axis=1) / scale
        sw = np.sqrt(self._kernel.weight(r))
        return _Rows(r * sw, Ji * sw[:, None], i[keep], Jj * sw[:, None], j[keep]), raw, ok

    def _sdf_rows(self, poses: np.ndarray, sampled: list[np.ndarray], field: ObjectField) -> _Rows | None:
        """E_sdf: ρ(|Ω(T_i^-1 p)|) for every sampled point where the field is known."""
        node = np.concatenate([np.full(len(s), k) for k, s in enumerate(sampled)])
        if node.size == 0:
            return None
        p = np.concatenate(sampled)
        bounds = np.cumsum([0] + [len(s) for s in sampled])
        inv = se3.inverse(poses)
        x = np.empty_like(p)
        for k, (s0, s1) in enumerate(zip(bounds[:-1], bounds[1:])):  # one product per node, not a per-row gather
            x[s0:s1] = p[s0:s1] @ inv[k, :3, :3].T + inv[k, :3, 3]
        sdf, grad, known = field.sdf_and_gradient(x)
        if not known.any():
            return None
        scale = self.cfg.sdf_scale_mm * 1e-3
        # d Ω(T^-1 p)/dδξ = ∇Ω^T R^T [-I, [p]_x] = [-m, m x p] with m = R ∇Ω.
        m = np.empty_like(grad)
        for k, (s0, s1) in enumerate(zip(bounds[:-1], bounds[1:])):
            m[s0:s1] = grad[s0:s1] @ poses[k, :3, :3].T
        keep = np.flatnonzero(known)
        r = sdf[keep] / scale
        m = m.take(keep, axis=0)
        J = np.concatenate([-m, _cross(m, p.take(keep, axis=0))], axis=1) / scale
        sw = np.sqrt(self._kernel.weight(r))
        return _Rows(r * sw, J * sw[:, None], node[keep])

    def _mask_rows(self, poses: np.ndarray, atlas: _Atlas, model: np.ndarray, free: np.ndarray) -> _Rows | None:
        """E_mask: the projected model must fall on the silhouette: residual = distance (px) from the projection to
        the nearest object-or-hand pixel, zero inside. Points projecting outside the crop carry no residual.

        All `free` (N,) bool nodes at once: the model (P,3) canonical frame in each one's camera, node-major rows."""
        nodes = np.flatnonzero(free)
        N, P = nodes.size, model.shape[0]
        q = (np.einsum("nab,pb->npa", poses[nodes, :3, :3], model) + poses[nodes, None, :3, 3]).reshape(-1, 3)
        node = np.repeat(nodes, P)
        u, v, inside = atlas.pixel(node, q)
        inside &= ~atlas.empty[node]
        flat = atlas.flat_index(node, u, v, inside)
        dist, grad = atlas.silhouette()
        d = np.where(inside, dist.take(flat), 0.0)
        out = np.flatnonzero(d > 0)
        if out.size == 0:
            return None
        scale = self.cfg.mask_scale_px
        qo, no, gu = q.take(out, axis=0), node[out], grad.take(flat[out], axis=0)
        zo = qo[:, 2]
        fx, fy = atlas.fx[no], atlas.fy[no]
        # dr/dq = (d(u,v)/dq)^T ∇d of the pinhole projection, then dq/dδξ = [I, -[q]_x].
        c = np.empty_like(qo)
        c[:, 0] = gu[:, 0] * fx / zo
        c[:, 1] = gu[:, 1] * fy / zo
        c[:, 2] = -(gu[:, 0] * fx * qo[:, 0] + gu[:, 1] * fy * qo[:, 1]) / zo**2
        J = np.concatenate([c, _cross(qo, c)], axis=1) / scale
        r = d[out] / scale
        sw = np.sqrt(self._kernel.weight(r))
        # The normaliser counts every projected model point, not only those outside: a pose whose projection is
        # almost all inside the silhouette is almost free of this term.
        pad = max(P * N - r.size, 0)
        return _Rows(np.concatenate([r * sw, np.zeros(pad)]),
                     np.concatenate([J * sw[:, None], np.zeros((pad, 6))]),
                     np.concatenate([no, np.zeros(pad, np.int64)]))

    def _pose_rows(self, poses: np.ndarray, anchors: np.ndarray, firm: np.ndarray) -> _Rows:
        """E_pose: ||log(T̄_i^-1 T_i)||² with the translation and rotation parts divided by their scales, the
        rotation part's weight multiplied by the (N,) factors `firm`."""
        cfg = self.cfg
        N = poses.shape[0]
        xi = se3.log(se3.inverse(anchors) @ poses)
        scale = np.concatenate([np.full(3, cfg.pose_scale_mm * 1e-3), np.full(3, np.radians(cfg.pose_scale_deg))])
        scale = np.broadcast_to(scale, (N, 6)).copy()
        scale[:, 3:] /= np.sqrt(firm)[:, None]
        xi = xi / scale
        # T̄^-1 exp(δξ^) T = T̄^-1 T exp((Ad_{T^-1} δξ)^): to first order the log moves by Ad_{T^-1} δξ.
        J = se3.adjoint(se3.inverse(poses)) / scale[:, :, None]
        return _Rows(xi.ravel(), J.reshape(-1, 6), np.repeat(np.arange(N), 6))

    # -- linear algebra ------------------------------------------------------------------------------------------

    @staticmethod
    def _accumulate(H: np.ndarray, g: np.ndarray, rows: _Rows, lam: float) -> float:
        """Add λ J^T J and λ J^T r of (already robust-weighted) rows into H (6N,6N), g (6N); return λ Σ r².

        Rows come in runs of one node (pair): each run's [J | r]^T [J | r] gives its 6x6 (12x12) block and
        gradient in one product; the blocks are then scattered into H together."""
        N = H.shape[0] // 6
        pair = rows.b is not None
        b_rows = rows.b if pair else rows.a
        key = rows.a * N + b_rows
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        bounds = np.r_[starts, key.size]
        Jr = np.concatenate([rows.Ja, rows.Jb, rows.r[:, None]] if pair else [rows.Ja, rows.r[:, None]], axis=1)
        G = lam * np.stack([Jr[s0:s1].T @ Jr[s0:s1] for s0, s1 in zip(bounds[:-1], bounds[1:])])
        a, b = rows.a[starts], b_rows[starts]
        Hb = np.zeros((N, N, 6, 6))  # Hb[i, j] = H[6i:6i+6, 6j:6j+6]
        gb = np.zeros((N, 6))
        np.add.at(Hb, (a, a), G[:, :6, :6])
        np.add.at(gb, a, G[:, :6, -1])
        if pair:
            np.add.at(Hb, (a, b), G[:, :6, 6:12])
            np.add.at(Hb, (b, a), G[:, 6:12, :6])
            np.add.at(Hb, (b, b), G[:, 6:12, 6:12])
            np.add.at(gb, b, G[:, 6:12, -1])
        H += Hb.transpose(0, 2, 1, 3).reshape(6 * N, 6 * N)
        g += gb.ravel()
        return float(lam * np.dot(rows.r, rows.r))

    def _solve(self, H: np.ndarray, g: np.ndarray) -> np.ndarray | None:
        """The damped Gauss-Newton step -H^-1 g, damped on the Jacobi-scaled system so that metres and radians
        are damped alike."""
        d = np.sqrt(np.maximum(np.diag(H), 1e-12))
        Hs = H / d[:, None] / d[None, :] + np.diag(np.full(len(d), self.cfg.damping))
        try:
            return np.linalg.solve(Hs, -g / d) / d
        except np.linalg.LinAlgError:
            return None

    def _clamp(self, dxi: np.ndarray) -> np.ndarray:
        rot = np.linalg.norm(dxi[:, 3:], axis=1, keepdims=True)
        tr = np.linalg.norm(dxi[:, :3], axis=1, keepdims=True)
        s = np.minimum(1.0, np.minimum(np.radians(self.cfg.max_step_deg) / np.maximum(rot, 1e-12),
                                       self.cfg.max_step_mm * 1e-3 / np.maximum(tr, 1e-12)))
        return dxi * s

    def _diagnose(self, poses: np.ndarray, atlas: _Atlas, geo: dict[str, np.ndarray], sampled: list[np.ndarray],
                  field: ObjectField | None, N: int, iterations: int, cost: float) -> GraphSolution:
        """How well the current frame (node 0) fits at the solution: its point-to-plane residual against the
        memory frames, the share of its points some memory frame confirms, and its agreement with the field.
        `geo`: the E_geo pairs from node 0 only."""
        geo_rms, support = float("nan"), 0.0
        n0 = len(sampled[0])
        _, raw, ok = self._geo_rows(poses, atlas, geo)
        if raw is not None and n0:
            tol = self.cfg.geo_scale_mm * 1e-3
            confirmed = np.zeros(n0, bool)
            residuals = []
            for _, _, s0, s1 in geo["segments"]:
                seg_ok = ok[s0:s1]
                confirmed |= seg_ok & (np.abs(raw[s0:s1]) < 2 * tol)
                residuals.append(raw[s0:s1][seg_ok])
            support = float(confirmed.mean())
            r = np.concatenate(residuals) if residuals else np.zeros(0)
            if r.size:
                geo_rms = 1e3 * float(np.sqrt(np.mean(np.minimum(r**2, (3 * tol) ** 2))))
        known_ratio, sdf_inliers = 0.0, 0.0
        if field is not None and n0:
            inv = se3.inverse(poses[0])
            sdf, _, known = field.sdf_and_gradient(sampled[0] @ inv[:3, :3].T + inv[:3, 3])
            known_ratio = float(known.mean())
            if known.any():
                sdf_inliers = float((np.abs(sdf[known]) < 2 * self.cfg.sdf_scale_mm * 1e-3).mean())
        return GraphSolution(poses, iterations, cost, geo_rms, support, known_ratio, sdf_inliers)
