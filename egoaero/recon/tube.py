"""A tube prior for the neural object field's completion: circular cross-sections about a spine that may bend.

Many everyday objects, or parts of them, are tubes: a banana, a tool's shaft and handle, a mug's handle, a
cable, a bottle's neck. The camera sees one side of each cross-section; the circle through the seen arc says
where the rest of it is. A surface of revolution (egoaero.recon.symmetry) is the special case of a straight
spine; a tube's spine can curve (a banana's concave side, which the banana itself hides from a camera on its
convex side) and its radius can change along it, and a part can be one where the whole object is none (a tool's
thin shaft beside its handle).

At seeds spread over the observed surface, a cross-section is fitted: the spine direction t is normal to the
surface normals around the seed, the section is the observed points in a thin slab normal to t, and the circle
is the least-squares solution of q_i = c + r n_i (each point lies one radius from the centre along its normal:
linear in c and r, and well posed on a partial arc, which a circle through the points alone is not); t is then
re-estimated as the direction the section's normals are all normal to, and the section taken again. A section
is kept where the circle fits within inlier_mm and the points' normals turn through at least min_arc_deg of it
without a gap (a box's edge: two normal directions at a right angle) and no view saw past the rest of its circle.

Generalised cylinders from range data: Binford 1971; the normal-line circle fit as in Tagliasacchi et al.,
"Curve skeleton extraction from incomplete point cloud" (ROSA), SIGGRAPH 2009. Written by hand: no maintained
library fits circular cross-sections to a partial point cloud with normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from egoaero.recon.completion import SeenPast, VirtualSurface


@dataclass(frozen=True)
class TubeConfig:
    """conf/recon/default.yaml `neural.tube`."""

    enabled: bool = True
    seeds: int = 600               # observed points a cross-section is fitted at (an even subsample)
    neighbourhood_mm: float = 8.0  # the seed's neighbours whose normals give the first spine direction ...
    min_turn_deg: float = 5.0      # ... spreading less than this: a flat patch, no cross-section
    slab_mm: float = 2.5           # the cross-section: observed points this near the plane normal to the spine ...
    reach_mm: float = 50.0         # ... and this near the seed
    iterations: int = 3            # the spine direction re-estimated from the section's normals
    inlier_mm: float = 1.5         # a section point this near its circle is on it
    min_points: int = 10           # a section needs this many points on its circle ...
    min_arc_deg: float = 100.0     # ... whose normals turn through this much of it ...
    max_gap_deg: float = 20.0      # ... without a gap wider than this (a box's edge: two directions 90 deg apart)
    max_gap_mm: float = 3.0        # ... or than this along the circle, whichever is wider
    max_radius_mm: float = 60.0    # wider circles: a flat-ish patch, left to the other priors
    min_share: float = 0.2         # of the seeds, this share must give a circle: the object is (partly) a tube
    part_share: float = 0.2        # beside a surface of revolution: the share of the surface it leaves must exceed
                                   # this (egoaero.recon.neural_field._tube_prior)
    step_deg: float = 10.0         # each circle completed by points this far apart
    carve_margin_mm: float = 2.0   # a circle's points tested this far inside it against the views' free space ...
    max_carved: float = 0.1        # ... more than this share seen past: the circle is dropped
    max_points: int = 6000         # the completion points kept (an even subsample)
    seed: int = 0


@dataclass(frozen=True)
class Tube:
    """The validated cross-sections of the observed surface (canonical frame, metres) and their completion.

    Attributes:
        centres: (k,3) circle centres.
        directions: (k,3) unit spine directions (each circle's plane normal).
        radii: (k,) circle radii, metres.
        share: share of the seeds whose cross-section gave a kept circle.
        completion: the circles' points off the observed surface, with outward (radial) normals.
    """

    centres: np.ndarray
    directions: np.ndarray
    radii: np.ndarray
    share: float
    completion: VirtualSurface


@dataclass(frozen=True)
class _Section:
    centre: np.ndarray  # (3,)
    direction: np.ndarray  # (3,) unit spine direction
    radius: float
    basis: np.ndarray  # (2,3) unit in-plane axes


def _spine_direction(normals: np.ndarray, min_turn: float) -> np.ndarray | None:
    """The direction (N,3) unit normals of a patch on a tube are all normal to, from how they turn: across the
    spine (their principal direction of change), and normal to both that and their mean. None on a flat patch."""
    mean = normals.mean(axis=0)
    if len(normals) < 3 or np.linalg.norm(mean) < 1e-6:
        return None
    w, v = np.linalg.eigh(np.cov(normals.T))
    if np.sqrt(max(w[-1], 0.0)) < np.sin(min_turn):
        return None
    t = np.cross(mean, v[:, -1])
    return t / np.linalg.norm(t)


def _circle(points: np.ndarray, normals: np.ndarray, origin: np.ndarray, t: np.ndarray
            ) -> tuple[np.ndarray, float, np.ndarray] | None:
    """The circle in the plane through `origin` normal to `t` that the (N,3) points, with their (N,3) normals,
    lie on, projected into that plane: least squares of q_i = c + r n_i. Returns (centre, radius, (2,3) in-plane
    basis), or None where the normals do not point away from a centre (r <= 0)."""
    q = points - np.outer((points - origin) @ t, t)
    n = normals - np.outer(normals @ t, t)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    e = np.cross(t, n.mean(axis=0))
    if np.linalg.norm(e) < 1e-9:
        return None
    e /= np.linalg.norm(e)
    f = np.cross(t, e)
    # Unknowns (a, b, r): c = origin + a e + b f; three equations per point.
    M = np.stack([np.broadcast_to(e, n.shape), np.broadcast_to(f, n.shape), n], axis=2).reshape(-1, 3)
    a, b, r = np.linalg.lstsq(M, (q - origin).ravel(), rcond=None)[0]
    if r <= 0:
        return None
    return origin + a * e + b * f, float(r), np.stack([e, f])


def _arc_deg(angles: np.ndarray, max_gap: float) -> float:
    """The longest arc (degrees) the (N,) angles (radians) cover without a gap wider than `max_gap` (radians)."""
    a = np.sort(angles)
    gaps = np.diff(np.concatenate([a, a[:1] + 2 * np.pi]))
    if gaps.max() <= max_gap:
        return 360.0
    # Start after the widest gap; runs split at every gap wider than max_gap.
    order = np.roll(np.arange(len(a)), -(int(np.argmax(gaps)) + 1))
    unwrapped = np.unwrap(a[order])
    breaks = np.flatnonzero(np.diff(unwrapped) > max_gap)
    starts, ends = np.concatenate([[0], breaks + 1]), np.concatenate([breaks, [len(a) - 1]])
    return float(np.degrees((unwrapped[ends] - unwrapped[starts]).max()))


def _section(seed: int, surface: np.ndarray, normals: np.ndarray, tree: cKDTree, cfg: TubeConfig
             ) -> _Section | None:
    """The cross-section through observed point `seed`, or None where none fits (see the module docstring)."""
    p = surface[seed]
    t = _spine_direction(normals[tree.query_ball_point(p, cfg.neighbourhood_mm * 1e-3)],
                         np.radians(cfg.min_turn_deg))
    if t is None:
        return None
    inlier = cfg.inlier_mm * 1e-3
    near = np.flatnonzero(np.linalg.norm(surface - p, axis=1) < cfg.reach_mm * 1e-3)
    for it in range(cfg.iterations):
        sel = near[np.abs((surface[near] - p) @ t) < cfg.slab_mm * 1e-3]
        for tolerance in (2 * inlier, 2 * inlier, inlier):  # refitted on the points near it: the section may
            fit = _circle(surface[sel], normals[sel], p, t)  # also cut another part of the object
            if fit is None:
                return None
            centre, radius, basis = fit
            q = surface[sel] - np.outer((surface[sel] - p) @ t, t)
            sel = sel[np.abs(np.linalg.norm(q - centre, axis=1) - radius) < tolerance]
            if len(sel) < cfg.min_points:
                return None
        if it < cfg.iterations - 1:
            # Normals all around a circle are normal to the spine: the least-scattered direction of the section's
            # normals, over an arc far wider than the seed's patch.
            n = normals[sel]
            t_new = np.linalg.eigh(n.T @ n)[1][:, 0]
            t = t_new if t_new @ t >= 0 else -t_new
    if radius > cfg.max_radius_mm * 1e-3:
        return None
    # The arc the section's normals turn through, not its points': near the two tangent points of a circle
    # inscribed in a box's edge the faces stay within inlier_mm of it (128 deg of points), but their normals
    # take two directions 90 deg apart.
    # A gap is judged in angle, or along the circle where few points sample a thin one (a 4 mm shaft).
    u = normals[sel] @ basis.T
    max_gap = max(np.radians(cfg.max_gap_deg), cfg.max_gap_mm * 1e-3 / radius)
    if _arc_deg(np.arctan2(u[:, 1], u[:, 0]), max_gap) < cfg.min_arc_deg:
        return None
    return _Section(centre, t, radius, basis)


def tube_prior(surface: np.ndarray, normals: np.ndarray, seen_past: SeenPast, cfg: TubeConfig,
               explained: np.ndarray | None = None) -> Tube | None:
    """The observed surface's validated circular cross-sections and the surface they complete, or None where
    fewer than min_share of the seeds give one.

    Args:
        surface: (N,3) observed object surface points, canonical frame, metres.
        normals: (N,3) their unit outward normals (egoaero.recon.completion.oriented_normals).
        seen_past: some keyframe saw past the point (it is outside).
        explained: (N,) bool, the points another prior completes already (a surface of revolution's inliers):
            no seeds there, so the tube completes only the rest (a tool's shaft beside its turned handle).
    """
    if not cfg.enabled or len(surface) < cfg.min_points:
        return None
    rng = np.random.default_rng(cfg.seed)
    seeds = np.arange(len(surface)) if explained is None else np.flatnonzero(~np.asarray(explained, bool))
    if len(seeds) < cfg.min_points:
        return None
    if len(seeds) > cfg.seeds:
        seeds = np.sort(rng.choice(seeds, cfg.seeds, replace=False))
    tree = cKDTree(surface)
    phi = np.radians(np.arange(0.0, 360.0, cfg.step_deg))
    ring = np.column_stack([np.cos(phi), np.sin(phi)])  # (P,2)
    margin, inlier = cfg.carve_margin_mm * 1e-3, cfg.inlier_mm * 1e-3
    sections = [sec for sec in (_section(int(s), surface, normals, tree, cfg) for s in seeds) if sec is not None]
    if len(sections) < cfg.min_share * len(seeds):
        return None
    centres, radii = np.array([sec.centre for sec in sections]), np.array([sec.radius for sec in sections])
    n = np.einsum("pj,kjc->kpc", ring, np.array([sec.basis for sec in sections]))  # (k,P,3) outward
    x = centres[:, None] + radii[:, None, None] * n
    new = (tree.query(x.reshape(-1, 3), distance_upper_bound=2 * inlier)[0] == np.inf).reshape(x.shape[:2])
    inset = np.minimum(margin, 0.5 * radii)[:, None, None]
    carved = np.zeros(new.shape, bool)
    carved[new] = seen_past((x - inset * n)[new])  # one query for every circle
    # A circle a view saw past (more than max_carved of its unseen part) is wrong there: dropped, not the prior.
    ok = carved.sum(axis=1) <= cfg.max_carved * np.maximum(new.sum(axis=1), 1)
    take = new & ~carved & ok[:, None]
    points, outward = x[take], n[take]
    share = float(ok.sum() / len(seeds))
    if share < cfg.min_share:
        return None
    completion = VirtualSurface(points, outward).subsample(cfg.max_points, rng)
    directions = np.array([sec.direction for sec in sections])
    return Tube(centres[ok], directions[ok], radii[ok], share, completion)
