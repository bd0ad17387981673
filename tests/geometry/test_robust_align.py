import numpy as np
import pytest

from egoaero.geometry import align, robust, so3
from egoaero.geometry.robust import KERNEL_NAMES, RobustKernel


@pytest.mark.parametrize("name", KERNEL_NAMES)
def test_weight_is_one_near_zero_and_monotone(name):
    k = RobustKernel(name, 0.005)
    r = np.linspace(0.0, 0.1, 2001)
    w = k.weight(r)
    assert w[0] == 1.0
    assert k.weight(np.array([1e-9]))[0] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(w) <= 1e-15)
    assert np.all((w >= 0.0) & (w <= 1.0))
    np.testing.assert_array_equal(k.weight(-r), w)
    # rho is even, zero at zero, quadratic near zero.
    assert k.rho(np.array([0.0]))[0] == 0.0
    np.testing.assert_allclose(k.rho(-r), k.rho(r), atol=0)
    assert k.rho(np.array([1e-6]))[0] == pytest.approx(0.5e-12, rel=1e-6)


@pytest.mark.parametrize("name", KERNEL_NAMES)
def test_weight_is_derivative_of_rho_over_r(name):
    c = 0.02
    r = np.linspace(-0.1, 0.1, 401)
    r = r[np.abs(r) > 1e-4]
    h = 1e-7
    drho = (robust.rho(r + h, name=name, scale=c) - robust.rho(r - h, name=name, scale=c)) / (2 * h)
    np.testing.assert_allclose(robust.weight(r, name=name, scale=c), drho / r, atol=1e-5)


def test_known_kernel_values():
    c = 1.0
    assert robust.weight(np.array([2.0]), name="huber", scale=c)[0] == pytest.approx(0.5)
    assert robust.rho(np.array([2.0]), name="huber", scale=c)[0] == pytest.approx(1.5)
    assert robust.weight(np.array([1.0]), name="cauchy", scale=c)[0] == pytest.approx(0.5)
    assert robust.weight(np.array([1.0, 3.0]), name="tukey", scale=c).tolist() == [0.0, 0.0]
    assert robust.rho(np.array([3.0]), name="tukey", scale=c)[0] == pytest.approx(1.0 / 6.0)
    assert robust.weight(np.array([100.0]), name="l2", scale=c)[0] == 1.0


def test_kernel_validation():
    with pytest.raises(ValueError):
        RobustKernel("welsch", 1.0)
    with pytest.raises(ValueError):
        RobustKernel("huber", 0.0)


def _known_transform(rng):
    R = so3.random_rotation(rng)
    t = rng.normal(size=3)
    P = rng.normal(size=(100, 3))
    return R, t, P


def test_kabsch_recovers_transform():
    rng = np.random.default_rng(0)
    R, t, P = _known_transform(rng)
    Q = P @ R.T + t
    R_est, t_est = align.kabsch(P, Q)
    np.testing.assert_allclose(R_est, R, atol=1e-12)
    np.testing.assert_allclose(t_est, t, atol=1e-12)
    assert np.linalg.det(R_est) == pytest.approx(1.0)


def test_kabsch_weights_ignore_outliers():
    rng = np.random.default_rng(1)
    R, t, P = _known_transform(rng)
    Q = P @ R.T + t
    Q[:10] += rng.normal(0.0, 1.0, (10, 3))
    w = np.ones(100)
    w[:10] = 0.0
    R_est, t_est = align.kabsch(P, Q, weights=w)
    np.testing.assert_allclose(R_est, R, atol=1e-12)
    np.testing.assert_allclose(t_est, t, atol=1e-12)
    R_bad, _ = align.kabsch(P, Q)
    assert np.abs(R_bad - R).max() > 1e-3


def test_kabsch_returns_proper_rotation_for_reflected_data():
    rng = np.random.default_rng(2)
    P = rng.normal(size=(50, 3))
    Q = P * np.array([1.0, 1.0, -1.0])  # a mirror image: best orthogonal map is a reflection
    R_est, _ = align.kabsch(P, Q)
    assert np.linalg.det(R_est) == pytest.approx(1.0)


def test_umeyama_recovers_similarity_and_matches_evo():
    from evo.core.geometry import umeyama_alignment

    rng = np.random.default_rng(3)
    R, t, P = _known_transform(rng)
    s = 1.7
    Q = s * P @ R.T + t
    s_est, R_est, t_est = align.umeyama(P, Q, with_scale=True)
    assert s_est == pytest.approx(s, rel=1e-12)
    np.testing.assert_allclose(R_est, R, atol=1e-12)
    np.testing.assert_allclose(t_est, t, atol=1e-12)
    s1, R1, t1 = align.umeyama(P, Q, with_scale=False)
    assert s1 == 1.0
    Qn = Q + rng.normal(0.0, 0.05, Q.shape)
    for with_scale in (False, True):
        s_e, R_e, t_e = align.umeyama(P, Qn, with_scale=with_scale)
        r_ev, t_ev, s_ev = umeyama_alignment(P.T, Qn.T, with_scale)
        assert s_e == pytest.approx(s_ev, rel=1e-12)
        np.testing.assert_allclose(R_e, r_ev, atol=1e-12)
        np.testing.assert_allclose(t_e, t_ev, atol=1e-12)


def test_align_rejects_bad_shapes():
    with pytest.raises(ValueError):
        align.kabsch(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError):
        align.kabsch(np.zeros((4, 3)), np.zeros((4, 3)), weights=np.zeros(4))
