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

import dataclasses
from dataclasses import dataclass

import numpy as np

from egoaero.recon.completion import SeenPast, VirtualSurface, not_seen_past


@dataclass(frozen=True)
class SymmetryConfig:
    """conf/recon/default.yaml `neural.symmetry`."""

    enabled: bool = True
    bin_mm: float = 4.0            # cross-sections along the axis this thick
    min_bin_points: int = 20       # a cross-section needs this many points ...
    min_arc_deg: float = 120.0     # ... covering this much of its circle about the axis
    inlier_mm: float = 1.5         # a point within this of its cross-section's circle is on the surface
    min_inliers: float = 0.6       # share of the observed surface that must be
    sphere_min_inliers: float = 0.8  # share within inlier_mm of one sphere: the sphere is the prior
    turns: int = 24                # copies turned by 360/turns degrees
    carve_margin_mm: float = 2.0   # a copy is tested this far inside its circle (pose and depth noise) ...
    max_carved: float = 0.1        # ... and the prior rejected where more than this share of them is seen past
    max_points: int = 6000         # the completion points kept (an even subsample)
    normal_neighbours: int = 16    # the normals of the line-geometry axis estimate: PCA of this many neighbours
    seed: int = 0


@dataclass(frozen=True)
class Revolution:
    """A surface of revolution: axis through `origin` along unit `axis` (canonical frame, metres), and its fit.

    A sphere (`radius` set) is one about every axis through its centre `origin` (`axis`: the fitted candidate's).

    Attributes:
        inliers: (N,) bool, observed points within inlier_mm of their cross-section's circle (of the sphere).
        rms_mm: RMS radial residual of the inliers, millimetres.
        completion: the inliers turned about the axis (points of the whole sphere) that no view saw past, with
            their outward normals turned alike.
        radius: the sphere's radius, metres, or None (a surface of revolution about one axis).
    """

    origin: np.ndarray
    axis: np.ndarray
    inliers: np.ndarray
    rms_mm: float
    completion: VirtualSurface
    radius: float | None = None


_NOTHING = VirtualSurface(np.zeros((0, 3)), np.zeros((0, 3)))


def _kasa(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic (Kasa) least-squares circle (d=2) or sphere (d=3) through (n,d) points: centre (d,), radius."""
    A = np.column_stack([2 * points, np.ones(len(points))])
    solution, *_ = np.linalg.lstsq(A, (points**2).sum(axis=1), rcond=None)
    centre, k = solution[:-1], solution[-1]
    return centre, float(np.sqrt(max(k + centre @ centre, 0.0)))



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
            c, r = _kasa(uv[sel])
            for _ in range(2):  # refitted on the points near it: a handle in the section pulls the circle
                near = np.abs(np.linalg.norm(uv[sel] - c, axis=1) - r) <= 2 * cfg.inlier_mm * 1e-3
                if near.sum() < cfg.min_bin_points:
                    break
                c, r = _kasa(uv[sel][near])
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
    return Revolution(origin, axis, inliers, rms, _NOTHING)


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


def _turned(on: VirtualSurface, origin: np.ndarray, axis: np.ndarray, turns: int) -> VirtualSurface:
    """(turns-1)*N copies of the N points (and their normals) turned about the axis by k*360/turns degrees,
    k = 1..turns-1."""
    h, radial = _split(on.points, origin, axis)
    on_axis = origin + np.outer(h, axis)
    side = np.cross(axis, radial)
    n_along = on.normals @ axis
    n_radial = on.normals - np.outer(n_along, axis)
    n_side = np.cross(axis, n_radial)
    points, normals = [], []
    for k in range(1, turns):
        a = 2 * np.pi * k / turns
        points.append(on_axis + np.cos(a) * radial + np.sin(a) * side)
        normals.append(np.outer(n_along, axis) + np.cos(a) * n_radial + np.sin(a) * n_side)
    if not points:
        return _NOTHING
    return VirtualSurface(np.concatenate(points), np.concatenate(normals))


def normal_axis(surface: np.ndarray, normals: np.ndarray, cfg: SymmetryConfig, iterations: int = 5
                ) -> np.ndarray | None:
    """The unit direction of the axis whose surface of revolution the (N,3) points' (N,3) unit normals
    (egoaero.recon.completion.oriented_normals) fit best, or None
    where the normals leave it undetermined (a sphere: every axis through its centre fits; a plane).

    A surface of revolution's normal lines all meet its axis, i.e. each normal n at p is orthogonal to the
    rotation's velocity c_bar + c x p (Pottmann & Randrup 1998, line geometry): the axis direction c minimises
    sum (n . c_bar + (p x n) . c)^2 over |c| = 1, c_bar eliminated in closed form; robust (Cauchy) reweighting on
    the residual per unit distance from the axis keeps a handle's normals out. Unlike the field's natural axes,
    this finds the axis of an object held tilted, with no table to stand on.

    Written by hand: no maintained library fits a linear line complex."""
    if len(surface) < 5:
        return None
    rng = np.random.default_rng(cfg.seed)
    pick = slice(None) if len(surface) <= cfg.max_points else rng.choice(len(surface), cfg.max_points,
                                                                          replace=False)
    sample, n = surface[pick], normals[pick]       # (sign irrelevant: the residual is linear)
    p = sample - sample.mean(axis=0)               # centred: the 6x6 system's conditioning
    m = np.cross(p, n)
    w = np.ones(len(p))
    for _ in range(max(iterations, 1)):
        sw = np.sqrt(w)[:, None]
        N, Mm = sw * n, sw * m
        # c_bar = -(N^T N)^+ N^T M c; the pseudo-inverse: a cylinder's normals leave the shift along its axis free
        G = np.linalg.pinv(N.T @ N) @ (N.T @ Mm)
        A = Mm.T @ Mm - Mm.T @ N @ G
        vals, vecs = np.linalg.eigh(0.5 * (A + A.T))
        c = vecs[:, 0]
        c_bar = -G @ c
        speed = np.linalg.norm(c_bar + np.cross(c, p), axis=1)
        r = (n @ c_bar + m @ c) / np.maximum(speed, 1e-9)   # sine of the normal's angle off the axis plane
        w = 1.0 / (1.0 + (r / 0.1) ** 2)
    # Undetermined: a second direction fits nearly as well (a sphere's normals meet every axis through it).
    return None if vals[1] < 2.0 * vals[0] else c  # eigh's eigenvectors are unit


def fit_sphere(surface: np.ndarray, cfg: SymmetryConfig) -> tuple[np.ndarray, float, np.ndarray, float]:
    """The sphere (N,3) points fit best: centre (3,), radius (metres), (N,) inliers within inlier_mm of it and
    their RMS residual (mm). Algebraic (Kasa) fit, refitted twice on the points near it (a handle, a stem)."""
    near = np.ones(len(surface), bool)
    centre, radius = surface.mean(axis=0), 0.0
    residual = np.linalg.norm(surface - centre, axis=1)
    for _ in range(3):
        if near.sum() < 4:
            break
        centre, radius = _kasa(surface[near])
        residual = np.abs(np.linalg.norm(surface - centre, axis=1) - radius)
        near = residual <= 2 * cfg.inlier_mm * 1e-3
    inliers = residual <= cfg.inlier_mm * 1e-3
    rms = float(np.sqrt(np.mean(residual[inliers] ** 2)) * 1e3) if inliers.any() else float("inf")
    return centre, radius, inliers, rms


def _sphere_points(centre: np.ndarray, radius: float, n: int) -> np.ndarray:
    """(n,3) points spread evenly over a sphere (Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    rho = np.sqrt(1 - z**2)
    return centre + radius * np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


def revolution_prior(surface: np.ndarray, normals: np.ndarray, axes: np.ndarray, seen_past: SeenPast,
                     cfg: SymmetryConfig) -> Revolution | None:
    """The best validated surface of revolution of the observed surface, or None.

    A sphere that most of the surface lies on (sphere_min_inliers) is preferred: it is the stronger model, and it
    completes the unseen side in every direction (a ball seen from above has no axis whose turns reach its
    underside).

    Args:
        surface: (N,3) observed object surface points, canonical frame, metres.
        normals: (N,3) their unit outward normals (egoaero.recon.completion.oriented_normals).
        axes: (3,3) the field's natural axes (columns; canonical frame): the candidates for the axis of
            revolution are its up direction (an object standing on the table), its long direction (one lying)
            and the axis the surface normals meet (normal_axis: one held at any tilt).
        seen_past: some keyframe saw past the point (it is outside).
    """
    if not cfg.enabled or len(surface) < cfg.min_bin_points * 2:
        return None
    best: Revolution | None = None
    candidates = [axes[:, 2], axes[:, 0]]
    estimated = normal_axis(surface, normals, cfg)
    if estimated is not None:
        candidates.append(estimated)
    for candidate in candidates:
        rev = fit_revolution(surface, candidate, cfg)
        if rev is None or rev.inliers.mean() < cfg.min_inliers or not _within_reach(surface, rev):
            continue
        if best is None or rev.inliers.mean() > best.inliers.mean():
            best = rev
    rng = np.random.default_rng(cfg.seed)
    margin = cfg.carve_margin_mm * 1e-3
    centre, radius, inliers, rms = fit_sphere(surface, cfg)
    if inliers.mean() >= cfg.sphere_min_inliers:
        axis = best.axis if best is not None else axes[:, 2]
        sphere = Revolution(centre, axis, inliers, rms, _NOTHING, radius)
        if _within_reach(surface, sphere):
            on_sphere = _sphere_points(centre, radius, cfg.max_points * 2)
            kept = not_seen_past(VirtualSurface(on_sphere, (on_sphere - centre) / radius),
                                 min(margin, 0.5 * radius), seen_past, rng, cfg.max_carved, cfg.max_points)
            if kept is not None:
                return dataclasses.replace(sphere, completion=kept)
    if best is None:
        return None
    pick = np.flatnonzero(best.inliers)
    if len(pick) > cfg.max_points:
        pick = pick[rng.choice(len(pick), cfg.max_points, replace=False)]
    copies = _turned(VirtualSurface(surface[pick], normals[pick]), best.origin, best.axis, cfg.turns)
    kept = not_seen_past(copies, margin, seen_past, rng, cfg.max_carved, cfg.max_points)
    return None if kept is None else dataclasses.replace(best, completion=kept)


def _within_reach(surface: np.ndarray, rev: Revolution) -> bool:
    """A plane fits a circle (a sphere) of any large radius: the axis (the centre) must lie within the observed
    surface's reach (a half cylinder seen from the front spans its diameter across the axis, twice its
    radius)."""
    _, radial = _split(surface[rev.inliers], rev.origin, rev.axis)
    span = np.ptp(radial @ _basis(rev.axis), axis=0).max()
    reach = np.linalg.norm(radial, axis=1).max() if rev.radius is None else rev.radius
    return bool(reach <= span)
