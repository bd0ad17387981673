"""SE(3): rigid transforms as 4x4 homogeneous matrices, batched over leading axes.

A pose ``T`` of shape (..., 4, 4) maps points from a source frame into a target
frame: ``x_target = R x_source + t`` (metres). Twists ``xi`` have shape
(..., 6) and are ordered ``(rho, phi)``: translation part first (metres),
rotation part second (radians), as in Barfoot's "State Estimation for Robotics".
"""

from __future__ import annotations

import numpy as np

from egoaero.geometry import so3

# Below this angle the series for the V-matrix coefficients replace the closed
# forms, whose cancellations (theta - sin theta, ...) lose digits. With terms up
# to theta^6 the truncation error at 0.1 rad is below 1e-15.
_SERIES_ANGLE = 0.1


def make_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Homogeneous pose from a rotation and a translation.

    Args:
        R: (..., 3, 3) rotation matrices.
        t: (..., 3) translations, metres.

    Returns:
        (..., 4, 4) poses.
    """
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    batch = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros((*batch, 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def rotation(T: np.ndarray) -> np.ndarray:
    """Rotation block (..., 3, 3) of poses (..., 4, 4)."""
    return np.asarray(T, dtype=float)[..., :3, :3]


def translation(T: np.ndarray) -> np.ndarray:
    """Translation (..., 3), metres, of poses (..., 4, 4)."""
    return np.asarray(T, dtype=float)[..., :3, 3]


def compose(T_ab: np.ndarray, T_bc: np.ndarray) -> np.ndarray:
    """Chain poses: ``T_ac = T_ab @ T_bc``.

    Args:
        T_ab: (..., 4, 4) frame b to frame a.
        T_bc: (..., 4, 4) frame c to frame b.

    Returns:
        (..., 4, 4) frame c to frame a.
    """
    return np.asarray(T_ab, dtype=float) @ np.asarray(T_bc, dtype=float)


def inverse(T: np.ndarray) -> np.ndarray:
    """Inverse pose ``[R^T, -R^T t]``.

    Uses ``R^T`` rather than a general matrix inverse: rotations read from
    datasets are not exactly orthonormal, and evo inverts the same way, so
    relative errors agree with it to the last digit.

    Args:
        T: (..., 4, 4) poses.

    Returns:
        (..., 4, 4) inverse poses.
    """
    Rt = np.swapaxes(rotation(T), -1, -2)
    t_inv = -np.einsum("...ij,...j->...i", Rt, translation(T))
    return make_pose(Rt, t_inv)


def hat(xi: np.ndarray) -> np.ndarray:
    """4x4 Lie-algebra matrix of a twist ``(rho, phi)``.

    Args:
        xi: (..., 6) twists, (metres, radians).

    Returns:
        (..., 4, 4) matrices ``[[hat(phi), rho], [0, 0]]``.
    """
    xi = np.asarray(xi, dtype=float)
    X = np.zeros((*xi.shape[:-1], 4, 4))
    X[..., :3, :3] = so3.hat(xi[..., 3:])
    X[..., :3, 3] = xi[..., :3]
    return X


def vee(X: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat`: (..., 4, 4) -> (..., 6) twists ``(rho, phi)``."""
    X = np.asarray(X, dtype=float)
    return np.concatenate([X[..., :3, 3], so3.vee(X[..., :3, :3])], axis=-1)


def _v_coefficients(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients b, c of ``V = I + b K + c K^2`` with ``K = hat(phi)``, |phi| = theta.

    b = (1 - cos theta) / theta^2, c = (theta - sin theta) / theta^3.
    """
    b = 0.5 * np.sinc(theta / (2.0 * np.pi)) ** 2
    t2 = theta**2
    small = theta < _SERIES_ANGLE
    safe = np.where(small, 1.0, theta)
    c_closed = (safe - np.sin(safe)) / safe**3
    c_series = 1.0 / 6.0 - t2 / 120.0 + t2**2 / 5040.0 - t2**3 / 362880.0
    return b, np.where(small, c_series, c_closed)


def _v_inverse_coefficient(theta: np.ndarray) -> np.ndarray:
    """Coefficient d of ``V^-1 = I - K / 2 + d K^2``.

    d = (1 - (theta / 2) cot(theta / 2)) / theta^2, finite on [0, pi].
    """
    t2 = theta**2
    small = theta < _SERIES_ANGLE
    safe = np.where(small, 1.0, theta)
    half = 0.5 * safe
    d_closed = (1.0 - half * np.cos(half) / np.sin(half)) / safe**2
    d_series = 1.0 / 12.0 + t2 / 720.0 + t2**2 / 30240.0 + t2**3 / 1209600.0
    return np.where(small, d_series, d_closed)


def exp(xi: np.ndarray) -> np.ndarray:
    """Exponential map with the full SE(3) V matrix (translation couples to rotation).

    Args:
        xi: (..., 6) twists ``(rho, phi)``: rho in metres, phi in radians.

    Returns:
        (..., 4, 4) poses ``[exp(phi^), V rho]``.
    """
    xi = np.asarray(xi, dtype=float)
    rho, phi = xi[..., :3], xi[..., 3:]
    theta = np.linalg.norm(phi, axis=-1)
    b, c = _v_coefficients(theta)
    K = so3.hat(phi)
    V = np.eye(3) + b[..., None, None] * K + c[..., None, None] * (K @ K)
    return make_pose(so3.exp(phi), np.einsum("...ij,...j->...i", V, rho))


def log(T: np.ndarray) -> np.ndarray:
    """Logarithm map; inverse of :func:`exp`.

    Args:
        T: (..., 4, 4) poses.

    Returns:
        (..., 6) twists ``(rho, phi)``, rho in metres, |phi| in [0, pi] radians.
    """
    phi = so3.log(rotation(T))
    theta = np.linalg.norm(phi, axis=-1)
    d = _v_inverse_coefficient(theta)
    K = so3.hat(phi)
    V_inv = np.eye(3) - 0.5 * K + d[..., None, None] * (K @ K)
    rho = np.einsum("...ij,...j->...i", V_inv, translation(T))
    return np.concatenate([rho, phi], axis=-1)


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply poses to a point set.

    Args:
        T: (..., 4, 4) poses, source frame to target frame.
        points: (N, 3) points in the source frame, metres.

    Returns:
        (..., N, 3) points in the target frame, metres.
    """
    points = np.asarray(points, dtype=float)
    R = rotation(T)
    return np.einsum("...ij,nj->...ni", R, points) + translation(T)[..., None, :]


def interpolate(T0: np.ndarray, T1: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """Geodesic (screw-motion) interpolation ``T0 exp(s log(T0^-1 T1))``.

    Args:
        T0: (..., 4, 4) start poses.
        T1: (..., 4, 4) end poses.
        s: scalar or (...) interpolation parameters (0 -> T0, 1 -> T1).

    Returns:
        (..., 4, 4) interpolated poses.
    """
    T0 = np.asarray(T0, dtype=float)
    delta = log(inverse(T0) @ np.asarray(T1, dtype=float))
    s = np.asarray(s, dtype=float)
    return T0 @ exp(s[..., None] * delta)


def apply_update(T: np.ndarray, dxi: np.ndarray) -> np.ndarray:
    """Left-multiplicative update ``exp(dxi^) @ T`` (perturbation in the target frame).

    Args:
        T: (..., 4, 4) poses.
        dxi: (..., 6) increments ``(rho, phi)``, metres and radians, expressed
            in the target frame of ``T``.

    Returns:
        (..., 4, 4) updated poses.
    """
    return exp(dxi) @ np.asarray(T, dtype=float)


def adjoint(T: np.ndarray) -> np.ndarray:
    """Adjoint for ``(rho, phi)`` twists: ``T exp(xi^) T^-1 == exp((Ad_T xi)^)``.

    Args:
        T: (..., 4, 4) poses.

    Returns:
        (..., 6, 6) matrices ``[[R, hat(t) R], [0, R]]``.
    """
    R = rotation(T)
    t = translation(T)
    Ad = np.zeros((*R.shape[:-2], 6, 6))
    Ad[..., :3, :3] = R
    Ad[..., :3, 3:] = so3.hat(t) @ R
    Ad[..., 3:, 3:] = R
    return Ad
