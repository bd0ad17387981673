"""What the completion priors share: oriented normals, the carving test and the convex bound."""

from __future__ import annotations

import numpy as np

from egoaero.geometry.plane import Plane
from egoaero.recon.completion import (
    VirtualSurface,
    convex_bounds,
    local_pca,
    not_seen_past,
    oriented_normals,
)


def _beyond(bounds: list[Plane], points: np.ndarray) -> np.ndarray:
    return np.max(np.stack([b.signed_distance(points) for b in bounds]), axis=0)


def _wall(rng: np.random.Generator, n: int = 4000) -> np.ndarray:
    """The front half of a cylinder wall (radius 4 cm) seen between heights 3 and 10 cm, facing -y."""
    a = rng.uniform(-np.pi, 0.0, n)
    return np.stack([0.04 * np.cos(a), 0.04 * np.sin(a), rng.uniform(0.03, 0.10, n)], axis=1)


def test_normals_face_the_camera_and_creases_stand_out():
    rng = np.random.default_rng(0)
    top = np.column_stack([rng.uniform(-0.05, 0.05, (3000, 2)), np.zeros(3000)])
    side = np.column_stack([rng.uniform(-0.05, 0.05, 3000), np.full(3000, -0.05), rng.uniform(-0.05, 0.0, 3000)])
    surface = np.concatenate([top, side])
    camera = np.array([0.0, -0.5, 0.5])
    toward = camera - surface
    n = oriented_normals(surface, toward / np.linalg.norm(toward, axis=1, keepdims=True), 16)
    assert np.mean(n[:3000, 2] > 0.99) > 0.95 and np.mean(n[3000:, 1] < -0.99) > 0.95
    _, variation = local_pca(surface, 16)
    edge = np.abs(surface[:, 1] + 0.05) + np.abs(surface[:, 2]) < 0.002  # along the crease
    flat = np.abs(surface[:, 1]) < 0.03  # the top, away from the crease
    assert variation[edge].mean() > 10 * variation[flat].mean()


def test_copies_seen_past_are_dropped_and_too_many_reject_the_prior():
    rng = np.random.default_rng(1)
    p = rng.uniform(-0.05, 0.05, (1000, 3))
    copies = VirtualSurface(p, np.tile([0.0, 0.0, 1.0], (1000, 1)))
    kept = not_seen_past(copies, 0.002, lambda x: x[:, 0] > 0.045, rng, max_carved=0.1, max_points=10000)
    assert kept is not None and len(kept) < 1000 and np.all(kept.points[:, 0] <= 0.045)
    assert not_seen_past(copies, 0.002, lambda x: x[:, 0] > 0.0, rng, max_carved=0.1, max_points=10000) is None


def test_the_convex_bound_closes_what_was_seen_and_reaches_the_table():
    rng = np.random.default_rng(2)
    wall = _wall(rng)
    bounds = convex_bounds(wall, [], 0.003, 4000, rng)
    assert bounds
    above, inside, behind = np.array([[0.0, -0.02, 0.12]]), np.array([[0.0, -0.02, 0.06]]), [[0.0, 0.02, 0.06]]
    assert _beyond(bounds, above)[0] > 0.01 and _beyond(bounds, inside)[0] < 0
    assert _beyond(bounds, np.array(behind))[0] > 0.01  # the unseen back: only a prior's points would reach it
    table = Plane(np.array([0.0, 0.0, -1.0]), 0.0)  # z = 0, normal into the table
    on_table = convex_bounds(wall, [table], 0.003, 4000, rng)
    low = np.array([[0.0, -0.03, 0.01]])  # below the lowest seen point, above the table
    assert _beyond(bounds, low)[0] > 0.01 and _beyond(on_table, low)[0] < 0
    assert convex_bounds(wall[:, :2].copy() @ np.eye(2, 3), [], 0.003, 4000, rng) == []  # flat: no bound


def test_a_priors_free_reach_stops_where_another_known_surface_comes_near():
    from egoaero.recon.neural_field import _free_reach

    # Two prior points facing +x; a known (observed) wall 8 mm in front of the first only.
    virtual = VirtualSurface(np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]]), np.array([[1.0, 0.0, 0.0]] * 2))
    side = np.linspace(-0.01, 0.01, 21)
    wall = np.stack(np.meshgrid([0.008], side, side), -1).reshape(-1, 3)
    reach = _free_reach(virtual, wall, 0.02)
    assert 0.002 <= reach[0] < 0.008 and reach[1] == 0.02, reach
    assert not _free_reach(virtual, wall, 0.0).any()
