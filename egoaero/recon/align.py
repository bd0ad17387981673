"""Refine-and-align: bring a finer mesh from an external model (the paper uses SAM3D) onto the coarse mesh.

The external mesh comes in its own frame and scale. It is aligned to M_coarse (canonical object frame, metres)
by a similarity transform x -> s R x + t: global hypotheses from the principal axes of both surfaces, each refined
by robust scaled ICP (nearest-neighbour correspondences in both directions, Huber weights, weighted Umeyama), and
the hypothesis with the smallest trimmed symmetric surface distance wins.

Written here rather than taken from a library: Open3D is not in the stack, and trimesh's `registration.icp` has
neither a robust kernel nor a symmetric (two-way) data term, which a partial or noisy coarse mesh needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy.spatial import cKDTree

from egoaero.geometry.align import umeyama
from egoaero.geometry.robust import weight as robust_weight


@dataclass(frozen=True)
class AlignConfig:
    """conf/recon/default.yaml `align`."""

    samples: int = 4000          # surface samples per mesh
    iterations: int = 40
    kernel_mm: float = 2.0       # Huber scale of the point distances in the canonical frame, mm
    trim: float = 0.9            # share of the closest distances the hypothesis score keeps
    stop_rel: float = 1e-5       # relative change of the transform that ends the iterations
    seed: int = 0


@dataclass(frozen=True)
class Similarity:
    """x_target = scale * R @ x_source + t (metres, target = canonical object frame)."""

    scale: float
    R: np.ndarray   # (3,3)
    t: np.ndarray   # (3,)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """(N,3) source-frame points -> (N,3) target-frame points."""
        return self.scale * points @ self.R.T + self.t

    def matrix(self) -> np.ndarray:
        """(4,4) homogeneous form."""
        M = np.eye(4)
        M[:3, :3] = self.scale * self.R
        M[:3, 3] = self.t
        return M


@dataclass(frozen=True)
class AlignResult:
    transform: Similarity
    trimmed_mm: float        # trimmed symmetric mean surface distance at the solution, mm
    hypotheses: int


def _principal_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centroid (3,), principal axes as columns (3,3), and RMS radius of a (N,3) sample."""
    c = points.mean(axis=0)
    X = points - c
    _, _, Vt = np.linalg.svd(X, full_matrices=False)
    return c, Vt.T, float(np.sqrt((X**2).sum(axis=1).mean()))


def _axis_hypotheses() -> list[np.ndarray]:
    """The 24 proper rotations that map principal axes onto principal axes (any order, any sign): a shape with
    two similar extents swaps its axes between two meshes."""
    out = []
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        for signs in product((1.0, -1.0), repeat=3):
            M = np.zeros((3, 3))
            M[np.arange(3), perm] = signs
            if np.linalg.det(M) > 0:
                out.append(M)
    return out


def _trimmed_mean(d: np.ndarray, trim: float) -> float:
    k = max(1, int(trim * d.size))
    return float(np.partition(d, k - 1)[:k].mean())


def _refine(src: np.ndarray, dst: np.ndarray, tree_dst: cKDTree, T: Similarity, cfg: AlignConfig,
            scale_unit: float) -> tuple[Similarity, float]:
    """Scaled ICP from T; returns the refined transform and its trimmed symmetric distance (metres). `scale_unit`
    (metres, the target's radius) makes the translation part of the stopping test relative."""
    c = cfg.kernel_mm * 1e-3
    for _ in range(cfg.iterations):
        moved = T.apply(src)
        d_fwd, j = tree_dst.query(moved)
        d_bwd, i = cKDTree(moved).query(dst)
        P = np.concatenate([src, src[i]])
        Q = np.concatenate([dst[j], dst])
        w = robust_weight(np.concatenate([d_fwd, d_bwd]), name="huber", scale=c)
        s, R, t = umeyama(P, Q, with_scale=True, weights=w)
        new = Similarity(s, R, t)
        change = abs(s / T.scale - 1.0) + np.linalg.norm(R - T.R) + np.linalg.norm(t - T.t) / scale_unit
        T = new
        if change < cfg.stop_rel:
            break
    moved = T.apply(src)
    d = np.concatenate([tree_dst.query(moved)[0], cKDTree(moved).query(dst)[0]])
    return T, _trimmed_mean(d, cfg.trim)


def align_similarity(source: np.ndarray, target: np.ndarray, cfg: AlignConfig) -> AlignResult:
    """Similarity taking the source surface onto the target surface.

    Args:
        source: (N,3) samples of the external (fine) mesh surface, its own frame and units.
        target: (M,3) samples of M_coarse's surface, canonical object frame, metres.
    """
    if source.shape[0] < 10 or target.shape[0] < 10:
        raise ValueError(f"need at least 10 surface samples per mesh, got {source.shape[0]} and {target.shape[0]}")
    cs, As, rs = _principal_frame(source)
    ct, At, rt = _principal_frame(target)
    if not (rs > 0 and rt > 0):
        raise ValueError("a mesh to align has no extent")
    tree = cKDTree(target)
    # Coarse-to-fine: every hypothesis on a subsample, the best few on the full samples.
    sub = source[:: max(1, source.shape[0] // 800)]
    tgt_sub = target[:: max(1, target.shape[0] // 800)]
    tree_sub = cKDTree(tgt_sub)
    coarse_cfg = AlignConfig(cfg.samples, max(10, cfg.iterations // 3), cfg.kernel_mm * 4, cfg.trim, cfg.stop_rel,
                             cfg.seed)
    scored = []
    for M in _axis_hypotheses():
        R = At @ M @ As.T
        s = rt / rs
        T0 = Similarity(s, R, ct - s * R @ cs)
        T, score = _refine(sub, tgt_sub, tree_sub, T0, coarse_cfg, rt)
        scored.append((score, T))
    scored.sort(key=lambda x: x[0])
    best: tuple[float, Similarity] | None = None
    for _, T0 in scored[:3]:
        T, score = _refine(source, target, tree, T0, cfg, rt)
        if best is None or score < best[0]:
            best = (score, T)
    assert best is not None
    return AlignResult(best[1], 1e3 * best[0], len(scored))
