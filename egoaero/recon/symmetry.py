"""A symmetry prior for the neural object field's completion: the surface of revolution the observed surface is
part of, where it is one.

A camera sees an object from one side; the field closes what no keyframe saw smoothly, but nothing tells it how
far the object reaches behind (a bottle seen from the front closed a few millimetres behind its axis: 13 mm where
the truth has 33). Many everyday objects (bottles, cans, jars, cups, balls) are surfaces of revolution about an
axis the observations pin down: each cross-section normal to the axis is an arc of a circle whose centre lies on
it. Where the observed surface fits such a surface within millimetres, its points turned about the axis are where
the unseen surface most plausibly is; they supervise the field's zero level set with a weight below the
observations' (L_sym), and only where no keyframe saw past them (space carving overrules the prior).

An object that is no surface of revolution (a box, a banana, a tool handle, a mug's handle) fails the fit (too
few inliers) or the carving test (its turned copies land where a view saw empty space): no prior. Points off the
surface of revolution (a mug's handle) are not turned.

Written by hand: no maintained library fits a surface of revolution to a partial point cloud.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SymmetryConfig:
    """conf/recon/default.yaml `neural.symmetry`."""

    enabled: bool = True
    bin_mm: float = 4.0            # cross-sections along the axis this thick
    min_bin_points: int = 20       # a cross-section needs this many points ...
    min_arc_deg: float = 120.0     # ... covering this much of its circle about the axis
    inlier_mm: float = 1.5         # a point within this of its cross-section's circle is on the surface
    min_inliers: float = 0.6       # share of the observed surface that must be
    turns: int = 24                # copies turned by 360/turns degrees
    carve_margin_mm: float = 2.0   # a copy is tested this far inside its circle (pose and depth noise) ...
    max_carved: float = 0.1        # ... and the prior rejected where more than this share of them is seen past
    max_points: int = 6000         # the completion points kept (an even subsample)
    seed: int = 0


@dataclass(frozen=True)
class Revolution:
    """A surface of revolution: axis through `origin` along unit `axis` (canonical frame, metres), and its fit.

    Attributes:
        inliers: (N,) bool, observed points within inlier_mm of their cross-section's circle.
        rms_mm: RMS radial residual of the inliers, millimetres.
        points: (M,3) the inliers turned about the axis and not seen past by any view, canonical frame, metres.
    """

    origin: np.ndarray
    axis: np.ndarray
    inliers: np.ndarray
    rms_mm: float
    points: np.ndarray


def _circle(uv: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic (Kasa) least-squares circle through (n,2) points: centre (2,), radius."""
    A = np.column_stack([2 * uv, np.ones(len(uv))])
    b = (uv**2).sum(axis=1)
    (cu, cv, k), *_ = np.linalg.lstsq(A, b, rcond=None)
    return np.array([cu, cv]), float(np.sqrt(max(k + cu**2 + cv**2, 0.0)))


def _basis(axis: np.ndarray) -> np.ndarray:
    """(3,2) orthonormal directions normal to the unit `axis`."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(axis, e1)])


def _split(points: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,3) points -> (N,) height along the unit axis through origin and (N,3) radial offsets from it."""
    rel = points - origin
    h = rel @ axis
    return h, rel - np.outer(h, axis)


def _coverage_deg(angles: np.ndarray, sectors: int = 24) -> float:
    """How much of the circle (degrees) (n,) angles (radians) cover, in sectors of 360/sectors degrees: a ring's
    arc covers its span, two small clusters far apart (a line crossing a circle twice) only their sectors."""
    occupied = np.unique(np.floor(np.mod(angles, 2 * np.pi) / (2 * np.pi) * sectors).astype(np.int64))
    return 360.0 * len(occupied) / sectors


def fit_revolution(surface: np.ndarray, axis: np.ndarray, cfg: SymmetryConfig) -> Revolution | None:
    """The surface of revolution about a line parallel to (tilted from) the unit `axis` that (N,3) observed
    surface points fit best, or None where too few cross-sections place the axis.

    Per cross-section (bins of bin_mm along the axis) a circle is fitted; the axis is the least-squares line
    through the circle centres (weighted by their points), refitted once on the inliers."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    origin = surface.mean(axis=0)
    inliers = np.ones(len(surface), bool)
    for _ in range(2):
        E = _basis(axis)
        rel = surface - origin
        h = rel @ axis
        uv = rel @ E
        edges = np.arange(h.min(), h.max() + cfg.bin_mm * 1e-3, cfg.bin_mm * 1e-3)
        bins = np.clip(np.digitize(h, edges) - 1, 0, max(len(edges) - 2, 0))
        centres, weights = [], []
        for b in np.unique(bins):
            sel = (bins == b) & inliers
            if sel.sum() < cfg.min_bin_points:
                continue
            c, r = _circle(uv[sel])
            for _ in range(2):  # refitted on the points near it: a handle in the section pulls the circle
                near = np.abs(np.linalg.norm(uv[sel] - c, axis=1) - r) <= 2 * cfg.inlier_mm * 1e-3
                if near.sum() < cfg.min_bin_points:
                    break
                c, r = _circle(uv[sel][near])
            d = uv[sel] - c
            d = d[np.abs(np.linalg.norm(d, axis=1) - r) <= 2 * cfg.inlier_mm * 1e-3]
            if _coverage_deg(np.arctan2(d[:, 1], d[:, 0])) < cfg.min_arc_deg:
                continue
            centres.append(origin + E @ c + axis * h[sel].mean())
            weights.append(sel.sum())
        if len(centres) < 2:
            return None
        C, w = np.array(centres), np.array(weights, float)
        mean = (w[:, None] * C).sum(axis=0) / w.sum()
        # The axis through the centres: their weighted principal direction (sign kept along the input axis).
        _, _, vt = np.linalg.svd(np.sqrt(w)[:, None] * (C - mean), full_matrices=False)
        direction = vt[0] if vt[0] @ axis >= 0 else -vt[0]
        if np.degrees(np.arccos(np.clip(direction @ axis, -1, 1))) < 20.0:
            axis = direction  # a tilt the centres clearly show; a few centres on a short object only add noise
        origin = mean
        inliers, rms = _on_revolution(surface, origin, axis, cfg)
    return Revolution(origin, axis, inliers, rms, np.zeros((0, 3)))


def _on_revolution(surface: np.ndarray, origin: np.ndarray, axis: np.ndarray, cfg: SymmetryConfig
                   ) -> tuple[np.ndarray, float]:
    """Which of the (N,3) points lie on a surface of revolution about the axis: the points are binned by height
    along the axis (bin_mm) and distance from it (2 inlier_mm); a cell's points are on it when they cover at
    least min_arc_deg about the axis. Walls (a cup's outer and inner one) and caps (its rim, a lid) pass; a handle
    covers a few degrees, a flat face only its few cells nearest the axis. Returns (N,) bool and the RMS spread of
    the inliers' distance from the axis within their cells, millimetres."""
    rel = surface - origin
    h = rel @ axis
    uv = rel @ _basis(axis)
    rho = np.linalg.norm(uv, axis=1)
    angle = np.arctan2(uv[:, 1], uv[:, 0])
    cell = np.stack([np.floor(h / (cfg.bin_mm * 1e-3)), np.floor(rho / (2 * cfg.inlier_mm * 1e-3))], axis=1)
    _, inverse, counts = np.unique(cell.astype(np.int64), axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    inliers = np.zeros(len(surface), bool)
    spread = []
    order = np.argsort(inverse, kind="stable")
    bounds = np.r_[0, np.cumsum(counts)]
    for k in range(len(counts)):
        idx = order[bounds[k]:bounds[k + 1]]
        if len(idx) >= cfg.min_bin_points // 4 and _coverage_deg(angle[idx]) >= cfg.min_arc_deg:
            inliers[idx] = True
            spread.append(rho[idx] - rho[idx].mean())
    rms = float(np.sqrt(np.mean(np.concatenate(spread) ** 2)) * 1e3) if spread else float("inf")
    return inliers, rms


def _turned(points: np.ndarray, origin: np.ndarray, axis: np.ndarray, turns: int) -> np.ndarray:
    """(turns-1)*N copies of (N,3) points turned about the axis by k*360/turns degrees, k = 1..turns-1."""
    h, radial = _split(points, origin, axis)
    on_axis = origin + np.outer(h, axis)
    side = np.cross(axis, radial)
    out = []
    for k in range(1, turns):
        a = 2 * np.pi * k / turns
        out.append(on_axis + np.cos(a) * radial + np.sin(a) * side)
    return np.concatenate(out) if out else np.zeros((0, 3))


def revolution_prior(surface: np.ndarray, axes: np.ndarray, seen_past: Callable[[np.ndarray], np.ndarray],
                     cfg: SymmetryConfig) -> Revolution | None:
    """The best validated surface of revolution of the observed surface, or None.

    Args:
        surface: (N,3) observed object surface points, canonical frame, metres.
        axes: (3,3) the field's natural axes (columns; canonical frame): the candidates for the axis of
            revolution are its up direction (an object standing on the table) and its long direction (one lying).
        seen_past: (M,3) canonical points -> (M,) bool, some keyframe saw past the point (it is outside).
    """
    if not cfg.enabled or len(surface) < cfg.min_bin_points * 2:
        return None
    best: Revolution | None = None
    for candidate in (axes[:, 2], axes[:, 0]):
        rev = fit_revolution(surface, candidate, cfg)
        if rev is None or rev.inliers.mean() < cfg.min_inliers:
            continue
        if best is None or rev.inliers.mean() > best.inliers.mean():
            best = rev
    if best is None:
        return None
    # A plane fits a circle of any large radius: the axis must lie within the observed surface's reach (a half
    # cylinder seen from the front spans its diameter across the axis, twice its radius).
    _, radial = _split(surface[best.inliers], best.origin, best.axis)
    span = np.ptp(radial @ _basis(best.axis), axis=0).max()
    if np.linalg.norm(radial, axis=1).max() > span:
        return None
    rng = np.random.default_rng(cfg.seed)
    on = surface[best.inliers]
    if len(on) > cfg.max_points:
        on = on[rng.choice(len(on), cfg.max_points, replace=False)]
    copies = _turned(on, best.origin, best.axis, cfg.turns)
    # The carving test a little inside each copy: a copy exactly on a true surface the views grazed would read
    # "seen past" from depth noise alone.
    _, radial = _split(copies, best.origin, best.axis)
    rho = np.linalg.norm(radial, axis=1, keepdims=True)
    probe = copies - radial / np.maximum(rho, 1e-9) * np.minimum(cfg.carve_margin_mm * 1e-3, 0.5 * rho)
    carved = seen_past(probe)
    if carved.mean() > cfg.max_carved:
        return None
    kept = copies[~carved]
    if len(kept) > cfg.max_points:
        kept = kept[rng.choice(len(kept), cfg.max_points, replace=False)]
    return Revolution(best.origin, best.axis, best.inliers, best.rms_mm, kept)
