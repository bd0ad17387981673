import numpy as np
from scipy.spatial.transform import Rotation

from egoaero.geometry import se3, so3


def _twists(rng: np.random.Generator, n: int) -> np.ndarray:
    rho = rng.normal(0.0, 0.5, (n, 3))
    axes = rng.standard_normal((n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [10.0 ** rng.uniform(-10, -2, n // 3), rng.uniform(0.0, np.pi - 1e-3, n - n // 3)]
    )
    return np.concatenate([rho, axes * angles[:, None]], axis=1)


def _random_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    return se3.make_pose(so3.random_rotation(rng, (n,)), rng.normal(0.0, 1.0, (n, 3)))


def test_exp_log_round_trip():
    rng = np.random.default_rng(0)
    xi = _twists(rng, 300)
    T = se3.exp(xi)
    np.testing.assert_allclose(se3.log(T), xi, rtol=1e-9, atol=1e-12)
    T_rand = _random_poses(rng, 100)
    np.testing.assert_allclose(se3.exp(se3.log(T_rand)), T_rand, atol=1e-12)


def test_exp_uses_coupled_v_matrix():
    # A pure rotation about z by pi/2 with rho along x moves along a screw:
    # t = V rho, and V != I (the decoupled approximation would give t = rho).
    theta = np.pi / 2
    xi = np.array([1.0, 0.0, 0.0, 0.0, 0.0, theta])
    t = se3.exp(xi)[:3, 3]
    expected = np.array([np.sin(theta) / theta, (1 - np.cos(theta)) / theta, 0.0])
    np.testing.assert_allclose(t, expected, atol=1e-15)
    # Matches the matrix exponential of the 4x4 algebra element.
    from scipy.linalg import expm

    rng = np.random.default_rng(1)
    for xi in _twists(rng, 20):
        np.testing.assert_allclose(se3.exp(xi), expm(se3.hat(xi)), atol=1e-12)


def test_exp_rotation_matches_scipy_and_zero():
    rng = np.random.default_rng(2)
    xi = _twists(rng, 50)
    expected = Rotation.from_rotvec(xi[:, 3:]).as_matrix()
    np.testing.assert_allclose(se3.exp(xi)[:, :3, :3], expected, atol=1e-14)
    np.testing.assert_allclose(se3.exp(np.zeros(6)), np.eye(4), atol=0)
    np.testing.assert_allclose(se3.log(np.eye(4)), np.zeros(6), atol=0)


def test_inverse_and_compose():
    rng = np.random.default_rng(3)
    T = _random_poses(rng, 50)
    I = np.broadcast_to(np.eye(4), T.shape)
    np.testing.assert_allclose(se3.inverse(T) @ T, I, atol=1e-12)
    np.testing.assert_allclose(se3.compose(T, se3.inverse(T)), I, atol=1e-12)
    # Uses R^T: for a slightly non-orthonormal R the result is [R^T, -R^T t], not inv().
    R = so3.exp(np.array([0.1, 0.2, 0.3])) * (1 + 1e-6)
    Tn = se3.make_pose(R, np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(se3.inverse(Tn)[:3, :3], R.T)
    np.testing.assert_allclose(se3.inverse(Tn)[:3, 3], -R.T @ np.array([1.0, 2.0, 3.0]), atol=0)


def test_transform_points():
    rng = np.random.default_rng(4)
    T = _random_poses(rng, 7)
    p = rng.normal(size=(30, 3))
    out = se3.transform_points(T, p)
    assert out.shape == (7, 30, 3)
    homo = np.concatenate([p, np.ones((30, 1))], axis=1)
    expected = np.einsum("bij,nj->bni", T, homo)[..., :3]
    np.testing.assert_allclose(out, expected, atol=1e-12)
    assert se3.transform_points(T[0], p).shape == (30, 3)


def test_interpolate_endpoints_and_midpoint():
    rng = np.random.default_rng(5)
    T0, T1 = _random_poses(rng, 2)
    np.testing.assert_allclose(se3.interpolate(T0, T1, 0.0), T0, atol=1e-12)
    np.testing.assert_allclose(se3.interpolate(T0, T1, 1.0), T1, atol=1e-12)
    mid = se3.interpolate(T0, T1, 0.5)
    # Two half steps of the screw motion make the whole motion.
    step = se3.inverse(T0) @ mid
    np.testing.assert_allclose(T0 @ step @ step, T1, atol=1e-12)
    # Rotation part is the SO(3) slerp.
    np.testing.assert_allclose(mid[:3, :3], so3.slerp(T0[:3, :3], T1[:3, :3], 0.5), atol=1e-12)
    assert se3.interpolate(T0, T1, np.linspace(0, 1, 5)).shape == (5, 4, 4)


def test_apply_update_is_left_multiplicative():
    rng = np.random.default_rng(6)
    T = _random_poses(rng, 1)[0]
    dxi = np.array([0.01, -0.02, 0.03, 0.0, 0.0, 0.0])
    # A pure translation increment shifts the translation in the target frame.
    np.testing.assert_allclose(se3.apply_update(T, dxi)[:3, 3], T[:3, 3] + dxi[:3], atol=1e-15)
    dxi = _twists(rng, 1)[0]
    np.testing.assert_allclose(se3.apply_update(T, dxi), se3.exp(dxi) @ T, atol=0)


def test_adjoint():
    rng = np.random.default_rng(7)
    T = _random_poses(rng, 10)
    xi = _twists(rng, 10)
    lhs = T @ se3.exp(xi) @ se3.inverse(T)
    rhs = se3.exp(np.einsum("bij,bj->bi", se3.adjoint(T), xi))
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_hat_vee():
    xi = np.arange(6.0)
    np.testing.assert_array_equal(se3.vee(se3.hat(xi)), xi)
