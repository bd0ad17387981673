"""Contact-optimization metrics: contact ratio before/after, penetration, wrist shift.

Fingers are indexed thumb, index, middle, ring, little = 0..4. Per-finger gaps
are signed distances to the object surface in metres (the paper's contact gap
statistic of each fingertip pad: > 0 floating, < 0 penetrating). A finger is
in contact when its gap is below the contact tolerance, so light penetration
counts as contact; depth of penetration is reported separately.
"""

from __future__ import annotations

import numpy as np

from egoaero.metrics._checks import as_array, frame_mask, same_shape

THUMB = 0
N_FINGERS = 5


def grasp_contact(
    gaps: np.ndarray, opposing_finger: np.ndarray, *, contact_tolerance: float
) -> np.ndarray:
    """Frames where the thumb and the opposing finger both touch the object.

    Args:
        gaps: (T, 5) signed per-finger gaps, metres.
        opposing_finger: (T,) int in 1..4, the frame's opposing finger.
        contact_tolerance: metres; a finger touches when its gap is below it.

    Returns:
        (T,) bool.
    """
    gaps = as_array(gaps, "gaps", (None, N_FINGERS))
    opp = np.asarray(opposing_finger)
    if opp.shape != (gaps.shape[0],) or not np.issubdtype(opp.dtype, np.integer):
        raise ValueError(f"opposing_finger must be ({gaps.shape[0]},) integers, got {opp.shape} {opp.dtype}")
    if np.any((opp < 1) | (opp >= N_FINGERS)):
        raise ValueError("opposing_finger must name a non-thumb finger (1..4)")
    rows = np.arange(gaps.shape[0])
    # NaN gaps (no hand) compare False: no contact.
    return (gaps[:, THUMB] < contact_tolerance) & (gaps[rows, opp] < contact_tolerance)


def contact_ratio(
    gaps: np.ndarray, grasp: np.ndarray, opposing_finger: np.ndarray, *, contact_tolerance: float
) -> float | None:
    """Fraction of grasp frames with thumb and opposing finger in contact.

    Args:
        gaps: (T, 5) signed per-finger gaps, metres.
        grasp: (T,) bool grasp (active manipulation) frames.
        opposing_finger: (T,) int; read only on grasp frames (1..4 there).
        contact_tolerance: metres.

    Returns:
        ratio in [0, 1]; None when there is no grasp frame.
    """
    gaps = as_array(gaps, "gaps", (None, N_FINGERS))
    grasp = frame_mask(grasp, gaps.shape[0], "grasp")
    if not grasp.any():
        return None
    touching = grasp_contact(
        gaps[grasp], np.asarray(opposing_finger)[grasp], contact_tolerance=contact_tolerance
    )
    return float(np.mean(touching))


def contact_metrics(
    gaps_before: np.ndarray,
    gaps_after: np.ndarray,
    grasp: np.ndarray,
    opposing_finger: np.ndarray,
    penetration_after: np.ndarray,
    wrist_before: np.ndarray,
    wrist_after: np.ndarray,
    *,
    contact_tolerance: float,
) -> dict[str, float | int | None]:
    """The contract's contact block.

    grasp_frames: number of grasp frames. contact_ratio_before/_after: see
    :func:`contact_ratio` (None without grasp frames). penetration_mm_max_after:
    largest penetration depth after optimization over every frame given (0 when
    nothing penetrates). wrist_shift_mm_max: largest wrist displacement made by
    the optimization over frames where both wrist positions are finite (0 when none).

    Args:
        gaps_before: (T, 5) signed per-finger gaps before optimization, metres.
        gaps_after: (T, 5) signed per-finger gaps after optimization, metres.
        grasp: (T,) bool grasp frames.
        opposing_finger: (T,) int opposing finger (1..4 on grasp frames).
        penetration_after: (T,) or (T, V) penetration depths >= 0 after
            optimization, metres (e.g. per frame or per hand vertex).
        wrist_before: (T, 3) wrist positions before, metres (any common frame).
        wrist_after: (T, 3) wrist positions after, metres, same frame.
        contact_tolerance: metres.

    Returns:
        grasp_frames, contact_ratio_before, contact_ratio_after,
        penetration_mm_max_after, wrist_shift_mm_max.
    """
    before = as_array(gaps_before, "gaps_before", (None, N_FINGERS))
    after = as_array(gaps_after, "gaps_after", (None, N_FINGERS))
    same_shape(before, after, "gaps_before and gaps_after")
    n = before.shape[0]
    grasp = frame_mask(grasp, n, "grasp")
    pen = np.asarray(penetration_after, dtype=float)
    if pen.ndim not in (1, 2) or pen.shape[0] != n:
        raise ValueError(f"penetration_after must be ({n},) or ({n}, V), got {pen.shape}")
    pen = pen[np.isfinite(pen)]
    if np.any(pen < 0.0):
        raise ValueError("penetration depths must be >= 0")
    w_b = as_array(wrist_before, "wrist_before", (n, 3))
    w_a = as_array(wrist_after, "wrist_after", (n, 3))
    shift = np.linalg.norm(w_a - w_b, axis=-1)
    shift = shift[np.isfinite(shift)]
    return {
        "grasp_frames": int(grasp.sum()),
        "contact_ratio_before": contact_ratio(
            before, grasp, opposing_finger, contact_tolerance=contact_tolerance
        ),
        "contact_ratio_after": contact_ratio(
            after, grasp, opposing_finger, contact_tolerance=contact_tolerance
        ),
        "penetration_mm_max_after": 1000.0 * float(pen.max()) if pen.size else 0.0,
        "wrist_shift_mm_max": 1000.0 * float(shift.max()) if shift.size else 0.0,
    }
