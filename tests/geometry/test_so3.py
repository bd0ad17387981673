import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from egoaero.geometry import so3


def _rotvecs(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random rotation vectors covering tiny, ordinary and near-pi angles."""
    axes = rng.standard_normal((n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [
            10.0 ** rng.uniform(-12, -3, n // 4),
            rng.uniform(0.0, np.pi, n // 2),
            np.pi - 10.0 ** rng.uniform(-12, -3, n - n // 4 - n // 2),
        ]
    )
    return axes * angles[:, None]


def test_hat_vee_cross_product():
    rng = np.random.default_rng(0)
    w, v = rng.standard_normal((2, 50, 3))
    W = so3.hat(w)
    np.testing.assert_allclose(W @ v[..., None], np.cross(w, v)[..., None], atol=1e-14)
    np.testing.assert_allclose(so3.vee(W), w, atol=0)
    np.testing.assert_allclose(W, -np.swapaxes(W, -1, -2), atol=0)


def test_exp_matches_scipy():
    rng = np.random.default_rng(1)
    w = _rotvecs(rng, 400)
    np.testing.assert_allclose(so3.exp(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-14)
    assert np.allclose(so3.exp(np.zeros(3)), np.eye(3), atol=0)


def test_log_inverts_exp_and_matches_scipy():
    rng = np.random.default_rng(2)
    w = _rotvecs(rng, 400)
    R = Rotation.from_rotvec(w).as_matrix()
    w_back = so3.log(R)
    # Near pi, w and -w are the same rotation; compare rotations, then angles.
    np.testing.assert_allclose(so3.exp(w_back), R, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(w_back, axis=1), np.linalg.norm(w, axis=1), atol=1e-9)
    ordinary = np.linalg.norm(w, axis=1) < np.pi - 1e-3
    np.testing.assert_allclose(w_back[ordinary], w[ordinary], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(so3.log(np.eye(3)), np.zeros(3), atol=0)


def test_log_exact_half_turn():
    for axis in np.eye(3):
        R = so3.exp(np.pi * axis)
        w = so3.log(R)
        assert np.linalg.norm(w) == pytest.approx(np.pi, abs=1e-12)
        np.testing.assert_allclose(np.abs(w) / np.pi, axis, atol=1e-12)


def test_batched_shapes():
    rng = np.random.default_rng(3)
    w = rng.standard_normal((4, 5, 3))
    assert so3.exp(w).shape == (4, 5, 3, 3)
    assert so3.log(so3.exp(w)).shape == (4, 5, 3)
    assert so3.geodesic_distance(so3.exp(w), np.eye(3)).shape == (4, 5)


def test_geodesic_distance_matches_scipy_magnitude():
    R0 = Rotation.random(300, random_state=5)
    R1 = Rotation.random(300, random_state=6)
    expected = (R0.inv() * R1).magnitude()
    got = so3.geodesic_distance(R0.as_matrix(), R1.as_matrix())
    np.testing.assert_allclose(got, expected, atol=1e-12)
    # Symmetric, zero on the diagonal.
    np.testing.assert_allclose(so3.geodesic_distance(R1.as_matrix(), R0.as_matrix()), got, atol=1e-12)
    np.testing.assert_allclose(so3.geodesic_distance(R0.as_matrix(), R0.as_matrix()), 0.0, atol=1e-7)


def test_geodesic_known_angle():
    R = so3.exp(np.array([0.0, 0.0, np.deg2rad(5.0)]))
    assert np.rad2deg(so3.geodesic_distance(np.eye(3), R)) == pytest.approx(5.0, abs=1e-12)


def test_slerp_matches_scipy():
    key = Rotation.random(2, random_state=7)
    s = np.linspace(0.0, 1.0, 11)
    expected = Slerp([0.0, 1.0], key)(s).as_matrix()
    R0, R1 = key.as_matrix()
    got = so3.slerp(R0, R1, s)
    assert got.shape == (11, 3, 3)
    np.testing.assert_allclose(got, expected, atol=1e-12)
    np.testing.assert_allclose(so3.interpolate(R0, R1, 0.0), R0, atol=1e-12)
    np.testing.assert_allclose(so3.interpolate(R0, R1, 1.0), R1, atol=1e-12)


def test_project_to_so3():
    rng = np.random.default_rng(8)
    R = so3.random_rotation(rng, (20,))
    noisy = R + 1e-3 * rng.standard_normal(R.shape)
    P = so3.project_to_so3(noisy)
    np.testing.assert_allclose(P @ np.swapaxes(P, -1, -2), np.broadcast_to(np.eye(3), P.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(P), 1.0, atol=1e-12)
    assert np.max(np.abs(P - R)) < 5e-3
    # A reflection maps to a proper rotation.
    assert np.linalg.det(so3.project_to_so3(np.diag([1.0, 1.0, -1.0]))) == pytest.approx(1.0)
    np.testing.assert_allclose(so3.project_to_so3(R), R, atol=1e-12)


def test_random_rotation_is_proper_and_seeded():
    R = so3.random_rotation(np.random.default_rng(9), (500,))
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_array_equal(R, so3.random_rotation(np.random.default_rng(9), (500,)))
    # Haar measure: the mean of uniform rotation matrices is zero.
    assert np.abs(R.mean(axis=0)).max() < 0.1


def test_quaternion_round_trip_matches_scipy():
    R = Rotation.random(100, random_state=10)
    q = so3.quaternion_from_matrix(R.as_matrix())
    xyzw = R.as_quat(canonical=True)
    np.testing.assert_allclose(q, np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1), atol=1e-12)
    np.testing.assert_allclose(so3.matrix_from_quaternion(q), R.as_matrix(), atol=1e-12)
