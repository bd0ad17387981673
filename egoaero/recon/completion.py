"""What the completion priors share (egoaero.recon.symmetry: a surface of revolution; egoaero.recon.mirror: mirror
planes): the observed surface's oriented normals, the prior's virtual surface (points with outward normals), the
test that keeps a prior only where no view saw past it, and the convex bound of all the object is known to reach.

A prior's points are virtual observations of the surface no keyframe saw: like a depth measurement, each says
where the surface is and which side of it is outside (its normal), so the field is supervised on both (L_sym).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from egoaero.geometry.plane import Plane

SeenPast = Callable[[np.ndarray], np.ndarray]
"""(M,3) canonical points -> (M,) bool: some keyframe saw past the point (it is outside the object)."""


@dataclass(frozen=True)
class VirtualSurface:
    """The surface a prior completes: (M,3) points and (M,3) unit outward normals, canonical frame, metres."""

    points: np.ndarray
    normals: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def subsample(self, max_points: int, rng: np.random.Generator) -> VirtualSurface:
        """At most `max_points` of the points, a random subsample kept in their order (self when there are fewer)."""
        if len(self) <= max_points:
            return self
        keep = np.sort(rng.choice(len(self), max_points, replace=False))
        return VirtualSurface(self.points[keep], self.normals[keep])


def local_pca(surface: np.ndarray, neighbours: int) -> tuple[np.ndarray, np.ndarray]:
    """The PCA of each of the (N,3) points' `neighbours` nearest points: (N,3) unit normals (unoriented) and (N,)
    surface variation lambda_min / sum(lambda) (0 on a plane, up to 1/3; large at a crease, where the normal is a
    blend of the faces' and fits neither)."""
    k = min(neighbours, len(surface))
    _, idx = cKDTree(surface).query(surface, k=k)
    local = surface[idx] - surface[idx].mean(axis=1, keepdims=True)
    _, sv, vt = np.linalg.svd(local, full_matrices=False)
    return vt[:, 2], sv[:, 2] ** 2 / np.maximum((sv**2).sum(axis=1), 1e-18)


def oriented_normals(surface: np.ndarray, toward: np.ndarray, neighbours: int) -> np.ndarray:
    """(N,3) unit normals of (N,3) observed surface points, from the PCA of each point's `neighbours` nearest
    points, oriented outward: toward the camera that measured the point ((N,3) unit directions `toward`)."""
    if min(neighbours, len(surface)) < 3:
        return np.asarray(toward, float).copy()
    n, _ = local_pca(surface, neighbours)
    return n * np.where(np.einsum("ij,ij->i", n, toward) < 0, -1.0, 1.0)[:, None]


def not_seen_past(copies: VirtualSurface, margin: float, seen_past: SeenPast, rng: np.random.Generator,
                  max_carved: float, max_points: int) -> VirtualSurface | None:
    """The copies that no view saw past, at most `max_points` of them (an even subsample); None when more than
    `max_carved` of them were seen past (the prior is wrong there).

    Each copy is tested `margin` (metres) inward along its normal: a copy exactly on a true surface the views
    grazed would read "seen past" from depth noise alone."""
    if not len(copies):
        return None
    carved = seen_past(copies.points - margin * copies.normals)
    if carved.mean() > max_carved:
        return None
    return VirtualSurface(copies.points[~carved], copies.normals[~carved]).subsample(max_points, rng)


def convex_bounds(points: np.ndarray, support: Sequence[Plane], margin: float, max_points: int,
                  rng: np.random.Generator) -> list[Plane]:
    """What bounds the object where no view and no prior says anything: the convex hull of the (N,3) points it
    is known to reach (the observed surface, a symmetry prior's completion), with their shadows on the support
    planes (it stands on the table), grown by `margin` (metres): its faces as planes, normals outward (a point at
    signed distance s > 0 beyond one is at least s outside the object).

    Without it the field fills unconstrained space out to its cube: a jar held in the hand, its bottom never
    seen and no table under it, came out 25 mm taller. An object part no view saw beyond the hull (its bottom
    behind the hand) is cut flat at the hull instead of guessed."""
    if len(points) > max_points:
        points = points[rng.choice(len(points), max_points, replace=False)]
    known = np.concatenate([points, *[points - np.outer(p.signed_distance(points), p.normal) for p in support]])
    try:
        # Facets within 1 mm of coplanar merged (Qhull's centrum test): tens of planes instead of hundreds, each
        # tested at every training sample.
        hull = ConvexHull(known, qhull_options="Qt C-0.001")
    except QhullError:  # flat or too few points: no bound
        return []
    equations = np.unique(np.round(hull.equations, 6), axis=0)  # a merged facet's triangles share one
    normals = equations[:, :3]                                    # Qhull's normals: unit, outward
    offsets = equations[:, 3] - np.maximum((known @ normals.T + equations[:, 3]).max(axis=0), 0.0)  # all inside
    return [Plane(n, float(d - margin)) for n, d in zip(normals, offsets)]
