"""The tube prior on point clouds seen from one side: a bent tube's hidden side is completed on the tube, a box
gives no tube, explained points seed nothing, and the same input gives the same output."""

from __future__ import annotations

import numpy as np

from egoaero.recon.completion import oriented_normals
from egoaero.recon.tube import TubeConfig, tube_prior

CFG = TubeConfig()
CAMERA = np.array([0.0, -0.3, 0.25])  # in front (-y) and above: the tube's back (+y) and underside are hidden


def _nothing_seen_past(points: np.ndarray) -> np.ndarray:
    return np.zeros(len(points), bool)


def _visible(points: np.ndarray, normals: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The points facing the camera (no self-occlusion test: the shapes are convex in each cross-section), with
    0.3 mm depth noise."""
    facing = np.einsum("ij,ij->i", normals, CAMERA - points) > 0.15 * np.linalg.norm(CAMERA - points, axis=1)
    return points[facing] + rng.normal(0, 3e-4, (int(facing.sum()), 3)), normals[facing]


def _bent_tube(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A banana-like tube bending in the horizontal plane: (n,3) surface points and outward normals, and its
    spine points and radii (for the distance to the true surface)."""
    t = rng.uniform(-0.45, 0.45, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    bend, span = 0.13, np.radians(95)
    ang = t * span
    spine = np.column_stack([bend * np.sin(ang), -bend * (1 - np.cos(ang)), np.full(n, 0.02)])
    across = np.column_stack([np.sin(ang), np.cos(ang), np.zeros(n)])  # in the bending plane, normal to the spine
    radius = 0.008 + 0.01 * np.cos(np.pi * t)
    normals = np.cos(phi)[:, None] * across + np.sin(phi)[:, None] * np.array([0.0, 0.0, 1.0])
    return spine + radius[:, None] * normals, normals, spine, radius


def _off_tube_mm(points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Distance (mm) of points to the true tube surface, by its densely sampled spine circles."""
    dense, _, _, _ = _bent_tube(200000, rng)
    from scipy.spatial import cKDTree

    return 1e3 * cKDTree(dense).query(points)[0]


def test_a_bent_tube_seen_from_one_side_is_completed_on_its_hidden_side():
    rng = np.random.default_rng(0)
    points, normals, _, _ = _bent_tube(12000, rng)
    seen, seen_normals = _visible(points, normals, rng)
    tube = tube_prior(seen, seen_normals, _nothing_seen_past, CFG)
    assert tube is not None and tube.share > 0.5, tube
    completion = tube.completion
    hidden = completion.normals[:, 1] > 0.5  # facing away from the camera: nothing observed there
    assert hidden.sum() > 200
    err = _off_tube_mm(completion.points, np.random.default_rng(1))
    # Measured: median 0.16 mm, 90th percentile 0.27 mm off the true tube (0.3 mm depth noise).
    assert np.median(err) < 0.6 and np.percentile(err, 90) < 1.5, np.percentile(err, [50, 90])
    again = tube_prior(seen, seen_normals, _nothing_seen_past, CFG)
    assert again is not None and np.array_equal(again.completion.points, completion.points)


def test_a_box_is_no_tube():
    rng = np.random.default_rng(0)
    half = np.array([0.04, 0.025, 0.06])
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = rng.uniform(-half, half, (4000, 3))
            p[:, axis] = sign * half[axis]
            n = np.zeros((4000, 3))
            n[:, axis] = sign
            faces.append((p, n))
    points, normals = np.concatenate([f[0] for f in faces]), np.concatenate([f[1] for f in faces])
    seen, exact = _visible(points + [0.0, 0.0, 0.06], normals, rng)
    toward = (CAMERA - seen) / np.linalg.norm(CAMERA - seen, axis=1, keepdims=True)
    # Exact normals, and the pipeline's PCA normals (blended across the edges); a circle inscribed in an edge
    # keeps both faces within inlier_mm over 128 deg of points, its normals in two directions.
    for seen_normals in (exact, oriented_normals(seen, toward, 16)):
        assert tube_prior(seen, seen_normals, _nothing_seen_past, CFG) is None


def test_circles_a_view_saw_past_are_dropped_and_explained_points_seed_nothing():
    rng = np.random.default_rng(0)
    points, normals, _, _ = _bent_tube(12000, rng)
    seen, seen_normals = _visible(points, normals, rng)
    everything_seen_past = lambda p: np.ones(len(p), bool)  # noqa: E731
    assert tube_prior(seen, seen_normals, everything_seen_past, CFG) is None
    assert tube_prior(seen, seen_normals, _nothing_seen_past, CFG, explained=np.ones(len(seen), bool)) is None


def test_beside_a_surface_of_revolution_the_tube_takes_only_a_part_it_leaves():
    from egoaero.recon.completion import VirtualSurface
    from egoaero.recon.neural_field import _tube_prior
    from egoaero.recon.symmetry import Revolution

    rng = np.random.default_rng(0)
    points, normals, _, _ = _bent_tube(12000, rng)
    seen, seen_normals = _visible(points, normals, rng)
    nothing = VirtualSurface(np.zeros((0, 3)), np.zeros((0, 3)))

    def revolution(inliers: np.ndarray) -> Revolution:
        return Revolution(np.zeros(3), np.array([0.0, 0.0, 1.0]), inliers, 0.5, nothing)

    # Almost all of the surface on the revolution: the rest is noise and hand bleed, no tube.
    assert _tube_prior(seen, seen_normals, _nothing_seen_past, revolution(rng.random(len(seen)) < 0.9), CFG) is None
    # Half of it off the revolution (x > 0: a tool's shaft): circles there only.
    part = _tube_prior(seen, seen_normals, _nothing_seen_past, revolution(seen[:, 0] < 0), CFG)
    assert part is not None and part.centres[:, 0].min() > -CFG.slab_mm * 1e-3, part
