"""Hand-object distances per contact region: the measurements contact optimization and quality assessment share.

The signed distance is the paper's s_t(x) = (x - pi_t(x))^T n(pi_t(x)) against area-weighted samples of the object
mesh (egoaero.geometry.surface.SurfaceSamples): > 0 floating, < 0 penetrating. A region's gap in a frame is the
distance statistic of its contact points: the mean over the `fraction` of its vertices nearest the object. Not the
median over the whole region: a fingertip pad wraps around the finger, so on a touching ground-truth grasp its
median vertex is 3-16 mm off the surface while the patch that touches is within a millimetre.
"""

from __future__ import annotations

import numpy as np

from egoaero.geometry.se3 import inverse, transform_points
from egoaero.geometry.surface import SurfaceSamples
from egoaero.hand.skeleton import FINGER_PAD_REGION, FINGERS, Region


def pad_vertex_sets(label: np.ndarray) -> list[np.ndarray]:
    """Vertex indices of each finger's pad (thumb: pulp), in FINGERS order (thumb..little).

    Args:
        label: (V,) int per-vertex Region labels.
    """
    return [np.flatnonzero(label == int(FINGER_PAD_REGION[f])) for f in FINGERS]


def thenar_vertices(label: np.ndarray) -> np.ndarray:
    """Vertex indices of the thenar region (V,) labels."""
    return np.flatnonzero(label == int(Region.THENAR))


def vertex_signed_distances(vertices: np.ndarray, object_pose: np.ndarray, surface: SurfaceSamples
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances of hand vertices to the object in one frame.

    Args:
        vertices: (N,3) hand vertices, table frame, metres.
        object_pose: (4,4) object-to-table.
        surface: samples of the object mesh, object frame.

    Returns:
        distance (N,) metres (> 0 outside); normal (N,3) the nearest sample's outward normal, table frame.
    """
    local = transform_points(inverse(object_pose), vertices)
    sd = surface.signed_distance(local)
    return sd.distance, sd.normal @ object_pose[:3, :3].T


def contact_count(region_size: int, fraction: float) -> int:
    """How many of a region's vertices are its contact points: ceil(fraction * size), at least 1 (0 if empty)."""
    return min(region_size, max(1, int(np.ceil(fraction * region_size)))) if region_size else 0


def contact_statistic(s: np.ndarray, fraction: float) -> np.ndarray:
    """(F,) the distance statistic of a region from its vertices' signed distances s (F,m): the mean of the
    contact_count(m, fraction) smallest; NaN for an empty region."""
    k = contact_count(s.shape[1], fraction)
    if k == 0:
        return np.full(len(s), np.nan)
    return np.partition(s, k - 1, axis=1)[:, :k].mean(axis=1)


def region_gaps(hand_vertices: np.ndarray, hand_valid: np.ndarray, object_poses: np.ndarray,
                object_valid: np.ndarray, surface: SurfaceSamples, regions: list[np.ndarray],
                fraction: float) -> np.ndarray:
    """(T,R) distance statistic (contact_statistic) of each region per frame, metres; NaN where the hand or the
    object has no pose or a region has no vertices.

    Args:
        hand_vertices: (T,V,3) table frame; hand_valid: (T,) bool.
        object_poses: (T,4,4) object-to-table; object_valid: (T,) bool.
        regions: R arrays of vertex indices.
    """
    T = len(hand_vertices)
    out = np.full((T, len(regions)), np.nan)
    sizes = [len(r) for r in regions]
    if not any(sizes):
        return out
    every = np.concatenate([r for r in regions if len(r)])
    bounds = np.cumsum([0] + [s for s in sizes if s])
    filled = [i for i, s in enumerate(sizes) if s]
    frames = np.flatnonzero(hand_valid & object_valid)
    if not len(frames):
        return out
    # One k-d tree query for every frame's region vertices.
    d, _ = batched_signed_distances(np.asarray(hand_vertices[frames][:, every], float), object_poses[frames], surface)
    for k, i in enumerate(filled):
        out[frames, i] = contact_statistic(d[:, bounds[k]:bounds[k + 1]], fraction)
    return out


def finger_gaps(hand_vertices: np.ndarray, hand_valid: np.ndarray, hand_label: np.ndarray,
                object_poses: np.ndarray, object_valid: np.ndarray, surface: SurfaceSamples,
                fraction: float) -> np.ndarray:
    """(T,5) per-finger contact gaps (thumb..little): the distance statistic of each fingertip pad, metres; NaN
    where the hand or the object has no pose. What the metrics contract's contact block and the quality report's
    per-finger states are computed from."""
    return region_gaps(hand_vertices, hand_valid, object_poses, object_valid, surface, pad_vertex_sets(hand_label),
                       fraction)


def batched_signed_distances(points: np.ndarray, object_poses: np.ndarray, surface: SurfaceSamples,
                             max_distance: float = np.inf, nearest: bool = False, workers: int = -1
                             ) -> tuple[np.ndarray, ...]:
    """Signed distances of many frames' hand points in one k-d tree query (the vectorised form of
    :func:`vertex_signed_distances`).

    Args:
        points: (F,M,3) hand points of F frames, table frame, metres.
        object_poses: (F,4,4) object-to-table of the same frames.
        surface: samples of the object mesh, object frame.
        max_distance: metres; points farther than this from every sample are not resolved (cheaper queries).
        workers: k-d tree query threads (-1 all cores; 1 for a handful of points, where threads cost more).

    Returns:
        distance (F,M) metres (> 0 outside; +inf for unresolved points: farther than max_distance, or not
        finite); normal (F,M,3) the nearest sample's outward normal in the table frame (0 for unresolved points);
        with nearest, also (F,M,3) the nearest sample pi(x), table frame.
    """
    F, M = points.shape[:2]
    if F == 0 or M == 0:
        return (np.zeros((F, M)), np.zeros((F, M, 3))) + ((np.zeros((F, M, 3)),) if nearest else ())
    R, q = object_poses[:, :3, :3], object_poses[:, :3, 3]
    # Object frame: R^T (x - q), per frame; as row vectors (x - q) R. Batched matmul: einsum does not use BLAS here
    # and cost a third of a contact optimization.
    local = (np.asarray(points, float) - q[:, None]) @ R
    flat = local.reshape(-1, 3)
    # A non-finite point (a simulation that blew up, a pose that is NaN) is unresolved, not a query error.
    queried = np.isfinite(flat).all(axis=1)
    if np.isfinite(max_distance):
        # Nor is a query needed for a point farther than max_distance from the samples' bounding ball (no sample
        # can be in reach): a hand away from the object costs one norm instead of the k-d tree's ~50 µs per call.
        centre, radius = surface.bounding_sphere
        queried &= np.linalg.norm(flat - centre, axis=1) <= radius + max_distance
    dist, index = np.full(F * M, np.inf), np.zeros(F * M, int)
    if queried.any():
        dist[queried], index[queried] = surface.tree.query(flat[queried], distance_upper_bound=max_distance,
                                                           workers=workers)
    found = np.isfinite(dist)
    index = np.where(found, index, 0)
    n_local = surface.normals[index] * found[:, None]
    s = np.einsum("ij,ij->i", flat - surface.points[index], n_local)
    s = np.where(found, s, np.inf).reshape(F, M)
    Rt = R.transpose(0, 2, 1)
    normal = n_local.reshape(F, M, 3) @ Rt
    if not nearest:
        return s, normal
    pi = surface.points[index].reshape(F, M, 3) @ Rt + q[:, None]
    return s, normal, pi
