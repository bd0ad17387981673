"""RANSAC plane fitting: the table under outliers, orientation and frame changes."""

import numpy as np
import pytest

from egoaero.geometry import se3, so3
from egoaero.geometry.plane import Plane, fit_plane


def _table(rng: np.random.Generator, n: int = 2000, noise: float = 0.001) -> np.ndarray:
    """Points of the plane z = 0.7 (camera-ish frame, metres) with 1 mm noise."""
    xy = rng.uniform(-0.4, 0.4, (n, 2))
    return np.column_stack([xy, 0.7 + rng.normal(0.0, noise, n)])


def test_the_plane_under_40_percent_outliers():
    rng = np.random.default_rng(0)
    inl = _table(rng)
    out = rng.uniform([-0.4, -0.4, 0.3], [0.4, 0.4, 0.68], (1300, 3))  # clutter in front of the table
    fitted = fit_plane(np.vstack([inl, out]), threshold=0.003, seed=0)
    assert fitted is not None
    plane, inliers = fitted
    assert np.degrees(np.arccos(min(abs(plane.normal[2]), 1.0))) < 0.5
    assert abs(plane.signed_distance(np.array([[0.0, 0.0, 0.7]]))[0]) < 5e-4
    assert inliers[:2000].mean() > 0.95 and inliers[2000:].mean() < 0.1


def test_orientation_and_frame_change():
    rng = np.random.default_rng(1)
    plane = fit_plane(_table(rng, noise=0.0), threshold=0.002)[0].facing_away_from(np.zeros(3))
    assert plane.signed_distance(np.zeros((1, 3)))[0] < 0 and plane.normal[2] > 0.999  # into the table
    T = se3.make_pose(so3.random_rotation(rng, ()), rng.normal(0, 0.3, 3))
    moved = plane.transformed(T)
    pts = _table(rng, 50, noise=0.0)
    np.testing.assert_allclose(moved.signed_distance(se3.transform_points(T, pts)), 0.0, atol=1e-9)
    probe = np.array([[0.1, 0.2, 0.9]])
    np.testing.assert_allclose(moved.signed_distance(se3.transform_points(T, probe)), plane.signed_distance(probe))


@pytest.mark.parametrize("points", [np.zeros((2, 3)), np.column_stack([np.linspace(0, 1, 50)] * 3)])
def test_no_plane_from_too_few_or_collinear_points(points):
    assert fit_plane(points, threshold=0.002) is None


def test_plane_dataclass_keeps_unit_normal():
    p = Plane(np.array([0.0, 0.0, 1.0]), -0.5)
    np.testing.assert_allclose(p.signed_distance(np.array([[0, 0, 1.0], [0, 0, 0.0]])), [0.5, -0.5])
