"""A mirror-symmetry prior for the neural object field's completion, where the object is no surface of revolution
(egoaero.recon.symmetry): the planes the observed surface is mirror-symmetric about.

Most everyday objects are symmetric about one plane or more (a box about three, a banana about the plane it bends
in and the one across its middle, a shoe, a drill). The camera sees one side; a face the camera saw whole (a
box's top) pins the plane down where the face is symmetric, and the plane maps what was seen (the front) onto what
was not (the back). Planes are proposed by point pairs that a reflection swaps (their bisector, where one's
normal reflected is the other's), scored by the share of the observed surface whose reflection lands on the
observed surface with a matching normal, refined like ICP, and kept where no view saw past the reflection (space
carving overrules the prior, as it does the revolution prior). Up to three near-orthogonal planes compose
(a box's back, far side and bottom from its front, near side and top).

Shape from symmetry on partial range data: Thrun & Wegbreit, ICCV 2005; pair voting: Mitra, Guibas & Pauly,
SIGGRAPH 2006. Written by hand: no maintained library detects mirror planes in a partial point cloud.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from egoaero.recon.completion import SeenPast, VirtualSurface, local_pca, not_seen_past


@dataclass(frozen=True)
class MirrorConfig:
    """conf/recon/default.yaml `neural.mirror`."""

    enabled: bool = True
    sample_points: int = 2000      # observed points the planes are proposed and scored on (an even subsample)
    pairs: int = 200000            # random point pairs voting for the plane that swaps them
    direction_bins: int = 2000     # plane normals binned on a Fibonacci sphere (about 4.5 deg apart) ...
    offset_bin_mm: float = 3.0     # ... and plane offsets in bins this wide
    normal_deg: float = 20.0       # one's normal reflected lies within this of the other's: the pair votes
    neighbours: int = 16           # the normals' PCA neighbourhood ...
    max_variation: float = 0.05    # ... points whose surface variation exceeds this (creases) are not compared
    candidates: int = 24           # the strongest bins refined and scored
    offset_reach_mm: float = 10.0  # a candidate's offset searched this far either side
    iterations: int = 5            # ICP refinement of a candidate plane
    inlier_mm: float = 2.0         # a reflected point this near an observed one (normals within normal_deg) agrees
    min_support: float = 0.2       # share of the off-plane surface whose reflection agrees: a mirror plane
    max_planes: int = 3
    min_angle_deg: float = 60.0    # between two planes that compose (near orthogonal: a finite group)
    carve_margin_mm: float = 2.0   # reflections tested this far inward against the views' free space ...
    max_carved: float = 0.1        # ... more than this share seen past: the plane is rejected
    max_points: int = 6000         # the completion points kept (an even subsample)
    seed: int = 0


@dataclass(frozen=True)
class Mirror:
    """Mirror planes u . x = d of the observed surface (canonical frame, metres) and the completion they give.

    Attributes:
        plane_normals: (k,3) unit plane normals u.
        plane_offsets: (k,) plane offsets d, metres.
        support: (k,) share of the off-plane observed surface each plane maps onto the observed surface.
        completion: the observed surface's reflections (by each plane and their compositions) that lie off the
            observed surface and that no view saw past, with their outward normals.
    """

    plane_normals: np.ndarray
    plane_offsets: np.ndarray
    support: np.ndarray
    completion: VirtualSurface


def reflect(points: np.ndarray, normals: np.ndarray, u: np.ndarray, d: float) -> tuple[np.ndarray, np.ndarray]:
    """(N,3) points and their (N,3) normals mirrored about the plane u . x = d."""
    s = points @ u - d
    return points - 2 * np.outer(s, u), normals - 2 * np.outer(normals @ u, u)


def _fibonacci(n: int) -> np.ndarray:
    """(n,3) unit directions spread evenly over the sphere."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    rho = np.sqrt(1 - z**2)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


class _Scorer:
    """How well a plane mirrors the (N,3) observed points (with unit normals) onto themselves.

    A reflection is testable where it lands on the observed surface (it agrees) or where a view saw past it (it
    contradicts); elsewhere (inside the object, behind what the views saw) nothing tells. A mirror plane is one
    whose reflections agree often and contradict rarely: a plane shifted off a box's middle moves the top face's
    reflection past its edge, into the space the views saw empty."""

    def __init__(self, surface: VirtualSurface, smooth: np.ndarray, sample: np.ndarray, seen_past: SeenPast,
                 cfg: MirrorConfig) -> None:
        """`smooth`: (N,) bool, the surface points whose normal is reliable (off creases); `sample`: indices of
        the smooth points that are reflected. A reflection landing next to a crease point tells nothing: the
        crease's blended normal fits neither face, and counting it as disagreement drew the plane away from the
        box edge next to a seen face (its mirror image, the face's free edge, agreed)."""
        self.surface, self.smooth, self.seen_past, self.cfg = surface, smooth, seen_past, cfg
        self.points, self.normals = surface.points[sample], surface.normals[sample]
        self.tree = cKDTree(surface.points)
        self.cos = np.cos(np.radians(cfg.normal_deg))

    def matches(self, u: np.ndarray, d: float, radius: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The testable off-plane points (indices into the sample; not landing at a crease), whether each one's
        reflection agrees with the observed surface within `radius` (metres), the observed point it lands on,
        and the off-plane points that landed at a crease."""
        off = np.flatnonzero(np.abs(self.points @ u - d) > self.cfg.inlier_mm * 1e-3)
        r, rn = reflect(self.points[off], self.normals[off], u, d)
        dist, k = self.tree.query(r, distance_upper_bound=radius)
        near = np.isfinite(dist)
        k = np.where(near, k, 0)
        crease = near & ~self.smooth[k]
        agree = near & ~crease & (np.einsum("ij,ij->i", rn, self.surface.normals[k]) >= self.cos)
        return off[~crease], agree[~crease], k[~crease], off[crease]

    def score(self, u: np.ndarray, d: float) -> tuple[float, float]:
        """The shares of the testable off-plane points whose reflections agree and contradict."""
        off, agree, _, _ = self.matches(u, d, self.cfg.inlier_mm * 1e-3)
        if not len(off):
            return 0.0, 0.0
        r, rn = reflect(self.points[off[~agree]], self.normals[off[~agree]], u, d)
        carved = self.seen_past(r - self.cfg.carve_margin_mm * 1e-3 * rn) if len(r) else np.zeros(0, bool)
        return float(agree.mean()), float(carved.sum() / len(off))

    def refine(self, u: np.ndarray, d: float, reach: float, fixed_normal: bool = False) -> tuple[np.ndarray, float]:
        """ICP for a mirror, then the offset within `reach` (metres) that agrees most and contradicts least.

        ICP: the plane that best swaps each off-plane point and the observed point its reflection lands on (its
        normal: the principal direction of their differences; its offset: their midpoints'). It settles the
        normal; the offset it leaves where it started (a face perpendicular to the plane reflects onto itself at
        any offset), so the offset is searched."""
        radius = 2 * self.cfg.inlier_mm * 1e-3
        for _ in range(0 if fixed_normal else self.cfg.iterations):
            off, agree, k, _ = self.matches(u, d, radius)
            if agree.sum() < 10:
                break
            p, q = self.points[off[agree]], self.surface.points[k[agree]]
            diff = p - q
            _, vecs = np.linalg.eigh(diff.T @ diff)
            new = vecs[:, -1] if vecs[:, -1] @ u >= 0 else -vecs[:, -1]
            u, d = new, float(np.mean(0.5 * (p + q) @ new))
            radius = self.cfg.inlier_mm * 1e-3
        step = self.cfg.inlier_mm * 1e-3
        for _ in range(2):  # coarse (the agreement tolerance), then fine around the best
            offsets = d + np.arange(-reach, reach + step / 2, step)
            objective = np.array([self.objective(u, o) for o in offsets])
            # The middle of the best plateau: within the agreement tolerance a face perpendicular to the plane
            # agrees at every offset, so the maximum alone lands anywhere on it.
            d = float(offsets[objective >= objective.max() - 0.005].mean())
            reach, step = step, step / 4
        return u, d

    def objective(self, u: np.ndarray, d: float) -> float:
        """Agreeing share less twice the contradicting one: a plane is ranked by it."""
        agree, contradict = self.score(u, d)
        return agree - 2.0 * contradict


def _proposals(points: np.ndarray, normals: np.ndarray, cfg: MirrorConfig, rng: np.random.Generator
               ) -> list[tuple[np.ndarray, float]]:
    """The candidate planes (unit normal, offset) most point pairs vote for: each pair a reflection could swap (far
    enough apart, one's normal mirrored onto the other's) votes for the plane bisecting it."""
    i, j = rng.integers(len(points), size=(2, cfg.pairs))
    diff = points[i] - points[j]
    dist = np.linalg.norm(diff, axis=1)
    ok = dist > 2 * cfg.inlier_mm * 1e-3
    u = diff[ok] / dist[ok, None]
    i, j = i[ok], j[ok]
    mirrored = normals[i] - 2 * np.einsum("ij,ij->i", normals[i], u)[:, None] * u
    ok = np.einsum("ij,ij->i", mirrored, normals[j]) >= np.cos(np.radians(cfg.normal_deg))
    u, i, j = u[ok], i[ok], j[ok]
    d = np.einsum("ij,ij->i", u, 0.5 * (points[i] + points[j]))
    # (u, d) and (-u, -d) are one plane: fold onto the hemisphere of a generic direction.
    flip = np.where(u @ np.array([0.267, 0.535, 0.802]) < 0, -1.0, 1.0)
    u, d = u * flip[:, None], d * flip
    if not len(u):
        return []
    direction_bin = cKDTree(_fibonacci(cfg.direction_bins)).query(u)[1]
    offset_bin = np.floor(d / (cfg.offset_bin_mm * 1e-3)).astype(np.int64)
    keys = direction_bin * (offset_bin.max() - offset_bin.min() + 1) + (offset_bin - offset_bin.min())
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    out = []
    for b in np.argsort(-counts, kind="stable")[:cfg.candidates]:
        sel = inverse.ravel() == b
        mean = u[sel].mean(axis=0)
        out.append((mean / np.linalg.norm(mean), float(d[sel].mean())))
    return out


def _composed(on: VirtualSurface, planes: list[tuple[np.ndarray, float]]) -> VirtualSurface:
    """The images of the surface under every non-trivial composition of the planes' reflections (2^k - 1)."""
    points, normals = [on.points], [on.normals]
    for u, d in planes:
        for k in range(len(points)):
            p, n = reflect(points[k], normals[k], u, d)
            points.append(p)
            normals.append(n)
    return VirtualSurface(np.concatenate(points[1:]), np.concatenate(normals[1:]))


def mirror_prior(surface: np.ndarray, normals: np.ndarray, axes: np.ndarray, seen_past: SeenPast,
                 cfg: MirrorConfig, support_normals: np.ndarray | None = None) -> Mirror | None:
    """The validated mirror planes of the observed surface and their completion, or None.

    Args:
        surface: (N,3) observed object surface points, canonical frame, metres.
        normals: (N,3) their unit outward normals (egoaero.recon.completion.oriented_normals).
        axes: (3,3) the field's natural axes (columns; canonical frame): planes normal to them (and to the
            surface's principal directions) are candidates besides the voted ones, their offsets searched across
            the whole surface (a box seen mostly from one side gives few pairs across its other planes).
        seen_past: some keyframe saw past the point (it is outside).
        support_normals: (k,3) unit normals of the planes the object stood on (egoaero.recon.support): no mirror
            plane parallel to one (within 90 - min_angle_deg) is kept. The support bounds that side already, and
            the band of the object the table segmentation took off shifts such a plane away from the table
            (a box's mid-height plane: 2 mm up, its bottom 4 mm too high).
    """
    if not cfg.enabled or len(surface) < 100:
        return None
    rng = np.random.default_rng(cfg.seed)
    # Only smooth points are reflected and compared (at a crease the normal blends the two faces').
    smooth = local_pca(surface, cfg.neighbours)[1] <= cfg.max_variation
    if smooth.sum() < 100:
        return None
    pick = np.flatnonzero(smooth)
    if len(pick) > cfg.sample_points:
        pick = np.sort(rng.choice(pick, cfg.sample_points, replace=False))
    scorer = _Scorer(VirtualSurface(surface, normals), smooth, pick, seen_past, cfg)
    tree = cKDTree(surface)
    table = np.zeros((0, 3)) if support_normals is None else np.asarray(support_normals, float).reshape(-1, 3)
    planes, support = _select(_candidates(scorer, axes, cfg, rng), scorer, table, tree, rng, cfg)
    if not planes:
        return None
    on = VirtualSurface(surface, normals).subsample(cfg.max_points, rng)
    # The planes passed on the smooth sample; the whole surface's images keep what no view saw past (a ragged
    # mask edge mirrored lands in the free space beside the object: it is dropped, the plane is not).
    completion = _completion(on, planes, tree, cfg.carve_margin_mm * 1e-3, seen_past, rng, cfg, max_carved=1.0)
    if completion is None:
        completion = VirtualSurface(np.zeros((0, 3)), np.zeros((0, 3)))
    return Mirror(np.array([u for u, _ in planes]), np.array([d for _, d in planes]), np.array(support),
                  completion)


def _candidates(scorer: _Scorer, axes: np.ndarray, cfg: MirrorConfig, rng: np.random.Generator
                ) -> list[tuple[float, np.ndarray, float]]:
    """The refined candidate planes (objective, unit normal, offset), best first: the voted ones, and those
    normal to the field's axes and the surface's principal directions (offsets searched across the surface)."""
    centred = scorer.points - scorer.points.mean(axis=0)
    principal = np.linalg.svd(centred, full_matrices=False)[2]
    proposals = [(u, cfg.offset_reach_mm * 1e-3, d) for u, d in _proposals(scorer.points, scorer.normals, cfg, rng)]
    for u in np.concatenate([axes.T, principal]):
        h = scorer.points @ u
        lo, hi = np.percentile(h, [1, 99])
        proposals.append((u, 0.5 * (hi - lo), 0.5 * (lo + hi)))
    scored: list[tuple[float, np.ndarray, float]] = []
    for u, reach, d in proposals:
        if any(abs(u @ v) > np.cos(np.radians(5.0)) and abs(d - e * np.sign(u @ v)) < reach for _, v, e in scored):
            continue  # the votes' next-strongest bins are mostly the same plane again
        u, d = scorer.refine(u, d, reach)
        scored.append((scorer.objective(u, d), u, d))
    return sorted(scored, key=lambda t: -t[0])


def _select(scored: list[tuple[float, np.ndarray, float]], scorer: _Scorer, table: np.ndarray, tree: cKDTree,
            rng: np.random.Generator, cfg: MirrorConfig) -> tuple[list[tuple[np.ndarray, float]], list[float]]:
    """The mirror planes kept, best first, at right angles to each other, none parallel to a (k,3) table
    normal; and the share of the surface each one agrees on."""
    sample = VirtualSurface(scorer.points, scorer.normals)
    planes: list[tuple[np.ndarray, float]] = []
    support: list[float] = []
    parallel = np.cos(np.radians(90.0 - cfg.min_angle_deg))
    for _, u, d in scored:
        if len(planes) >= cfg.max_planes:
            break
        if np.any(np.abs(table @ u) > parallel):
            continue
        if any(abs(u @ v) > np.cos(np.radians(cfg.min_angle_deg)) for v, _ in planes):
            continue  # the same plane again, or one that would not compose into a finite group with it
        if planes:
            # Two mirror planes of an object meet at a right angle (a box's; any other angle than 90 deg
            # generates more planes than the object has): the normal is made orthogonal to the planes kept,
            # and the offset searched again.
            V = np.array([v for v, _ in planes])
            u = u - V.T @ (V @ u)
            u /= np.linalg.norm(u)
            d = scorer.refine(u, d, cfg.offset_reach_mm * 1e-3, fixed_normal=True)[1]
        agree, contradict = scorer.score(u, d)
        if agree < cfg.min_support or contradict > cfg.max_carved:
            continue
        if _completion(sample, planes + [(u, d)], tree, cfg.carve_margin_mm * 1e-3, scorer.seen_past, rng,
                       cfg) is None:
            continue  # a view saw past where the plane puts the unseen surface
        planes.append((u, d))
        support.append(agree)
    return planes, support


def _completion(on: VirtualSurface, planes: list[tuple[np.ndarray, float]], tree: cKDTree, margin: float,
                seen_past: SeenPast, rng: np.random.Generator, cfg: MirrorConfig,
                max_carved: float | None = None) -> VirtualSurface | None:
    """The planes' images of the surface off the observed surface (what they add) that no view saw past, or None
    where more than max_carved (default: the config's) of them were seen past."""
    images = _composed(on, planes)
    new = tree.query(images.points, distance_upper_bound=cfg.inlier_mm * 1e-3)[0] == np.inf
    if not new.any():  # a symmetric object seen all round: the planes add nothing
        return VirtualSurface(np.zeros((0, 3)), np.zeros((0, 3)))
    return not_seen_past(VirtualSurface(images.points[new], images.normals[new]), margin, seen_past, rng,
                         cfg.max_carved if max_carved is None else max_carved, cfg.max_points)
