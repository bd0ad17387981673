"""Camera trajectory metrics, as evo computes them.

Trajectories are (T, 4, 4) camera-to-world poses, metres, with the same
timestamps (frame i of the estimate corresponds to frame i of the reference).

ate_rmse_mm equals ``evo_ape tum ref est --align`` (translation part, RMSE);
rpe_trans_rmse_mm equals ``evo_rpe tum ref est`` with its defaults
(translation part, delta = 1 frame, consecutive pairs, RMSE).
"""

from __future__ import annotations

import numpy as np

from egoaero.geometry import align, se3
from egoaero.metrics._checks import as_array, same_shape


def _trajectories(est: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    est = as_array(est, "est", (None, 4, 4))
    ref = as_array(ref, "ref", (None, 4, 4))
    same_shape(est, ref, "est and ref")
    if est.shape[0] == 0:
        raise ValueError("empty trajectory")
    if not (np.isfinite(est).all() and np.isfinite(ref).all()):
        raise ValueError("camera trajectories must be finite")
    return est, ref


def ate_errors_m(est: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Absolute translation errors after rigid Umeyama alignment (no scale) of est onto ref.

    Args:
        est: (T, 4, 4) estimated camera-to-world poses.
        ref: (T, 4, 4) reference camera-to-world poses.

    Returns:
        (T,) position errors, metres.
    """
    est, ref = _trajectories(est, ref)
    p_est, p_ref = se3.translation(est), se3.translation(ref)
    _, R, t = align.umeyama(p_est, p_ref, with_scale=False)
    return np.linalg.norm(p_est @ R.T + t - p_ref, axis=-1)


def rpe_translation_errors_m(est: np.ndarray, ref: np.ndarray, delta: int = 1) -> np.ndarray:
    """Relative translation errors over consecutive pairs ``(i, i + delta)``.

    ``E_i = (Q_i^-1 Q_{i+delta})^-1 (P_i^-1 P_{i+delta})`` with Q the reference
    and P the estimate; the error is ``||trans(E_i)||``. Inverses use ``R^T``
    as evo does.

    Args:
        est: (T, 4, 4) estimated camera-to-world poses.
        ref: (T, 4, 4) reference camera-to-world poses.
        delta: frame step (>= 1).

    Returns:
        (len(range(0, T - delta, delta)),) errors, metres.
    """
    est, ref = _trajectories(est, ref)
    if delta < 1:
        raise ValueError(f"delta must be >= 1, got {delta}")
    i = np.arange(0, est.shape[0] - delta, delta)
    if i.size == 0:
        raise ValueError(f"a trajectory of {est.shape[0]} poses has no pair {delta} frames apart")
    q_rel = se3.inverse(ref[i]) @ ref[i + delta]
    p_rel = se3.inverse(est[i]) @ est[i + delta]
    E = se3.inverse(q_rel) @ p_rel
    return np.linalg.norm(se3.translation(E), axis=-1)


def _rmse(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def camera_metrics(est: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """The contract's camera block.

    Args:
        est: (T, 4, 4) estimated camera-to-world poses, metres (T >= 2).
        ref: (T, 4, 4) reference camera-to-world poses, metres.

    Returns:
        ate_rmse_mm, rpe_trans_rmse_mm.
    """
    return {
        "ate_rmse_mm": 1000.0 * _rmse(ate_errors_m(est, ref)),
        "rpe_trans_rmse_mm": 1000.0 * _rmse(rpe_translation_errors_m(est, ref, delta=1)),
    }
