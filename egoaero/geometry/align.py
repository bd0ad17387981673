"""Closed-form rigid and similarity alignment of corresponding point sets.

Both solve for the transform taking points ``P`` (source frame) onto points
``Q`` (target frame), ``Q_i ~ s R P_i + t``, in metres.
"""

from __future__ import annotations

import numpy as np


def _check_pairs(P: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    P = np.asarray(P, dtype=float)
    Q = np.asarray(Q, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape != Q.shape:
        raise ValueError(f"expected two (N, 3) arrays of equal shape, got {P.shape} and {Q.shape}")
    if P.shape[0] == 0:
        raise ValueError("cannot align empty point sets")
    return P, Q


def _weighted_svd(
    P: np.ndarray, Q: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centroids, centred P and the sign-corrected SVD pieces of the cross-covariance."""
    w = w / w.sum()
    p_mean = w @ P
    q_mean = w @ Q
    Pc = P - p_mean
    cov = (Q - q_mean).T @ (w[:, None] * Pc)  # sum_i w_i (q_i - q)(p_i - p)^T
    U, d, Vt = np.linalg.svd(cov)
    S = np.ones(3)
    # Flip the weakest axis when the best orthogonal map is a reflection.
    if np.linalg.det(U) * np.linalg.det(Vt) < 0.0:
        S[2] = -1.0
    return p_mean, q_mean, Pc, U * S @ Vt, d * S


def kabsch(
    P: np.ndarray, Q: np.ndarray, weights: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Proper rigid transform minimising ``sum_i w_i ||R P_i + t - Q_i||^2``.

    For degenerate configurations (fewer than three non-collinear points) the
    rotation is not unique; one minimiser is returned.

    Args:
        P: (N, 3) source points, metres.
        Q: (N, 3) corresponding target points, metres.
        weights: (N,) non-negative weights with a positive sum; None = uniform.

    Returns:
        R: (3, 3) rotation, det +1.
        t: (3,) translation, metres.
    """
    P, Q = _check_pairs(P, Q)
    w = _check_weights(weights, P.shape[0])
    p_mean, q_mean, _, R, _ = _weighted_svd(P, Q, w)
    return R, q_mean - R @ p_mean


def _check_weights(weights: np.ndarray | None, n: int) -> np.ndarray:
    if weights is None:
        return np.ones(n)
    w = np.asarray(weights, dtype=float)
    if w.shape != (n,) or np.any(w < 0.0) or not w.sum() > 0.0:
        raise ValueError("weights must be (N,), non-negative, with a positive sum")
    return w


def umeyama(
    P: np.ndarray, Q: np.ndarray, with_scale: bool, weights: np.ndarray | None = None
) -> tuple[float, np.ndarray, np.ndarray]:
    """Umeyama (1991) similarity minimising ``sum_i w_i ||s R P_i + t - Q_i||^2``.

    Unweighted, the same estimator as ``evo.core.geometry.umeyama_alignment``
    (what ``evo_ape --align [--correct_scale]`` uses).

    Args:
        P: (N, 3) source points, metres.
        Q: (N, 3) corresponding target points, metres.
        with_scale: estimate the scale ``s``; otherwise ``s = 1``.
        weights: (N,) non-negative weights with a positive sum; None = uniform.

    Returns:
        s: scale (unitless).
        R: (3, 3) rotation, det +1.
        t: (3,) translation, metres.
    """
    P, Q = _check_pairs(P, Q)
    w = _check_weights(weights, P.shape[0])
    p_mean, q_mean, Pc, R, d_signed = _weighted_svd(P, Q, w)
    s = 1.0
    if with_scale:
        var_p = float(w @ np.sum(Pc**2, axis=1) / w.sum())
        if not var_p > 0.0:
            raise ValueError("cannot estimate a scale from coincident source points")
        s = float(d_signed.sum() / var_p)
    return s, R, q_mean - s * (R @ p_mean)


def kabsch_batched(P: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Many small unweighted Kabsch problems at once (RANSAC hypotheses).

    Args:
        P: (B, n, 3) source points per problem, metres.
        Q: (B, n, 3) corresponding target points, metres.

    Returns:
        R: (B, 3, 3) rotations, det +1.
        t: (B, 3) translations, metres, with ``Q ~ R P + t``.
    """
    P = np.asarray(P, dtype=float)
    Q = np.asarray(Q, dtype=float)
    p_mean = P.mean(axis=1)
    q_mean = Q.mean(axis=1)
    cov = np.einsum("bni,bnj->bij", Q - q_mean[:, None], P - p_mean[:, None])
    U, _, Vt = np.linalg.svd(cov)
    S = np.ones((P.shape[0], 3))
    S[:, 2] = np.sign(np.linalg.det(U) * np.linalg.det(Vt))
    S[S[:, 2] == 0, 2] = 1.0
    R = (U * S[:, None, :]) @ Vt
    t = q_mean - np.einsum("bij,bj->bi", R, p_mean)
    return R, t
