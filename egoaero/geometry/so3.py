"""SO(3): rotation matrices and their Lie algebra, batched over leading axes.

Every function accepts arrays with any number of leading batch axes ``...``.
Rotation vectors ``w`` have shape (..., 3) and are in radians (axis * angle);
rotation matrices ``R`` have shape (..., 3, 3) and map vectors from a source
frame into a target frame (``x_target = R @ x_source``).
"""

from __future__ import annotations

import numpy as np

# Below this angle the Taylor series replace the closed forms, whose
# divisions by theta lose precision (or divide by zero).
_SMALL_ANGLE = 1e-6


def hat(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of a 3-vector, so that ``hat(w) @ v == cross(w, v)``.

    Args:
        w: (..., 3) vectors.

    Returns:
        (..., 3, 3) skew-symmetric matrices.
    """
    w = np.asarray(w, dtype=float)
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    out = np.zeros(w.shape + (3,))  # filled in place: nested np.stack was a hot spot of the pose graph
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def vee(W: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat`.

    Only the skew-symmetric part of ``W`` is read, so a nearly skew matrix
    maps to its closest 3-vector.

    Args:
        W: (..., 3, 3) matrices.

    Returns:
        (..., 3) vectors.
    """
    W = np.asarray(W, dtype=float)
    return 0.5 * np.stack(
        [
            W[..., 2, 1] - W[..., 1, 2],
            W[..., 0, 2] - W[..., 2, 0],
            W[..., 1, 0] - W[..., 0, 1],
        ],
        axis=-1,
    )


def exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues' formula).

    Args:
        w: (..., 3) rotation vectors, radians.

    Returns:
        (..., 3, 3) rotation matrices.
    """
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)
    # np.sinc is sin(pi x)/(pi x) with the limit handled at 0, and
    # (1 - cos t)/t^2 == sinc(t/2)^2 / 2 avoids the cancellation in 1 - cos t.
    a = np.sinc(theta / np.pi)
    b = 0.5 * np.sinc(theta / (2.0 * np.pi)) ** 2
    K = hat(w)
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + a[..., None, None] * K + b[..., None, None] * (K @ K)


def _quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) ordered (w, x, y, z) from (..., 3, 3) matrices.

    Shepperd's method: of the four algebraically equivalent formulas, the one
    with the largest pivot is used, which is well conditioned for every
    rotation, including those near pi. Matrices that are only approximately
    orthonormal map to the quaternion of a nearby rotation.
    """
    R = np.asarray(R, dtype=float)
    r00, r11, r22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    trace = r00 + r11 + r22
    # Unnormalised candidates (w, x, y, z), one per pivot.
    cand_x = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], 1.0 + r00 - r11 - r22,
         R[..., 1, 0] + R[..., 0, 1], R[..., 2, 0] + R[..., 0, 2]], axis=-1)
    cand_y = np.stack(
        [R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] + R[..., 0, 1],
         1.0 - r00 + r11 - r22, R[..., 2, 1] + R[..., 1, 2]], axis=-1)
    cand_z = np.stack(
        [R[..., 1, 0] - R[..., 0, 1], R[..., 2, 0] + R[..., 0, 2],
         R[..., 2, 1] + R[..., 1, 2], 1.0 - r00 - r11 + r22], axis=-1)
    cand_w = np.stack(
        [1.0 + trace, R[..., 2, 1] - R[..., 1, 2],
         R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    candidates = np.stack([cand_x, cand_y, cand_z, cand_w], axis=-2)
    pivot = np.argmax(np.stack([r00, r11, r22, trace], axis=-1), axis=-1)
    q = np.take_along_axis(candidates, pivot[..., None, None], axis=-2)[..., 0, :]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix; inverse of :func:`exp`.

    Stable for angles near 0 and near pi (goes through the quaternion).

    Args:
        R: (..., 3, 3) rotation matrices.

    Returns:
        (..., 3) rotation vectors, radians, with norm in [0, pi].
    """
    q = _quaternion_from_matrix(R)
    # q and -q are the same rotation; w >= 0 picks the angle in [0, pi].
    q = np.where(q[..., :1] < 0.0, -q, q)
    qw, v = q[..., 0], q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    theta = 2.0 * np.arctan2(n, qw)
    small = n < _SMALL_ANGLE
    safe_n = np.where(small, 1.0, n)
    # theta / n -> 2 / qw as n -> 0 (series 2/qw * (1 - n^2 / (3 qw^2))).
    series = 2.0 / qw * (1.0 - n**2 / (3.0 * qw**2))
    scale = np.where(small, series, theta / safe_n)
    return v * scale[..., None]


def angle(R: np.ndarray) -> np.ndarray:
    """Rotation angle of rotation matrices.

    Args:
        R: (..., 3, 3) rotation matrices.

    Returns:
        (...) angles in radians, in [0, pi].
    """
    q = _quaternion_from_matrix(R)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


def geodesic_distance(R0: np.ndarray, R1: np.ndarray) -> np.ndarray:
    """Geodesic distance on SO(3): the angle of ``R0^T R1``.

    Args:
        R0: (..., 3, 3) rotation matrices.
        R1: (..., 3, 3) rotation matrices (broadcast against ``R0``).

    Returns:
        (...) angles in radians, in [0, pi].
    """
    R0 = np.asarray(R0, dtype=float)
    return angle(np.swapaxes(R0, -1, -2) @ np.asarray(R1, dtype=float))


def interpolate(R0: np.ndarray, R1: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """Spherical linear interpolation ``R0 exp(s log(R0^T R1))``.

    ``s = 0`` gives ``R0``, ``s = 1`` gives ``R1``, along the shortest
    geodesic (for an exact half turn either direction is shortest).

    Args:
        R0: (..., 3, 3) start rotations.
        R1: (..., 3, 3) end rotations.
        s: scalar or (...) interpolation parameters (unitless; values outside
            [0, 1] extrapolate).

    Returns:
        (..., 3, 3) interpolated rotations (shape broadcast from the inputs).
    """
    R0 = np.asarray(R0, dtype=float)
    delta = log(np.swapaxes(R0, -1, -2) @ np.asarray(R1, dtype=float))
    s = np.asarray(s, dtype=float)
    return R0 @ exp(s[..., None] * delta)


slerp = interpolate


def project_to_so3(M: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix in the Frobenius norm (SVD, det forced to +1).

    Args:
        M: (..., 3, 3) arbitrary real matrices.

    Returns:
        (..., 3, 3) rotation matrices.
    """
    U, _, Vt = np.linalg.svd(np.asarray(M, dtype=float))
    d = np.sign(np.linalg.det(U @ Vt))
    # det(U V^T) == 0 only for degenerate input; any sign is then as near.
    d = np.where(d == 0.0, 1.0, d)
    D = np.broadcast_to(np.eye(3), U.shape).copy()
    D[..., 2, 2] = d
    return U @ D @ Vt


def random_rotation(rng: np.random.Generator, shape: tuple[int, ...] = ()) -> np.ndarray:
    """Rotations drawn uniformly (Haar measure) from SO(3).

    Args:
        rng: numpy random generator (the only source of randomness).
        shape: batch shape ``...`` of the output.

    Returns:
        (*shape, 3, 3) rotation matrices.
    """
    # A normalised isotropic Gaussian 4-vector is a uniform unit quaternion.
    q = rng.standard_normal((*shape, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return matrix_from_quaternion(q)


def matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    """Rotation matrices from quaternions ordered (w, x, y, z).

    Args:
        q: (..., 4) quaternions (normalised here; need not be unit).

    Returns:
        (..., 3, 3) rotation matrices.
    """
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ordered (w, x, y, z) with w >= 0.

    Args:
        R: (..., 3, 3) rotation matrices.

    Returns:
        (..., 4) unit quaternions (w, x, y, z).
    """
    q = _quaternion_from_matrix(R)
    return np.where(q[..., :1] < 0.0, -q, q)
