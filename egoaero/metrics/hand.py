"""Hand metrics: wrist (root) error before/after depth correction and MPJPE.

Joints are (T, 21, 3) in MANO joint order, camera frame, metres; joint 0 is
the wrist (root). A frame counts only where its mask is True and both the
estimate and the ground truth are finite (ground truth may be NaN where the
hand is not annotated).
"""

from __future__ import annotations

import numpy as np

from egoaero.metrics._checks import as_array, finite_frames, frame_mask, mean_or_none, same_shape

ROOT = 0


def _frames(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None, name: str) -> np.ndarray:
    return frame_mask(valid, pred.shape[0], name) & finite_frames(pred) & finite_frames(gt)


def root_errors_m(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Wrist position error per frame.

    Args:
        pred: (T, J, 3) estimated joints, metres.
        gt: (T, J, 3) true joints, metres.

    Returns:
        (T,) metres.
    """
    return np.linalg.norm(pred[:, ROOT] - gt[:, ROOT], axis=-1)


def mpjpe_m(
    pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None, *, root_relative: bool
) -> float | None:
    """Mean per-joint position error over valid frames and all joints.

    Args:
        pred: (T, J, 3) estimated joints, camera frame, metres.
        gt: (T, J, 3) true joints, camera frame, metres.
        valid: (T,) bool frames to use; None = all finite frames.
        root_relative: subtract each hand's root first (articulation only) or
            compare absolute camera-frame positions.

    Returns:
        metres, None when no frame is valid.
    """
    pred = as_array(pred, "pred", (None, None, 3))
    gt = as_array(gt, "gt", (None, None, 3))
    same_shape(pred, gt, "pred and gt")
    ok = _frames(pred, gt, valid, "valid")
    p, g = pred[ok], gt[ok]
    if root_relative:
        p = p - p[:, ROOT : ROOT + 1]
        g = g - g[:, ROOT : ROOT + 1]
    return mean_or_none(np.linalg.norm(p - g, axis=-1).reshape(-1))


def hand_metrics(
    joints_before: np.ndarray,
    joints_after: np.ndarray,
    joints_gt: np.ndarray,
    *,
    valid_before: np.ndarray | None,
    valid_after: np.ndarray | None,
) -> dict[str, float | None]:
    """The contract's hand block.

    root_err_mm_before / _after: mean wrist error of the raw estimator output
    and of the depth-corrected hand. mpjpe_mm: absolute (camera-frame) MPJPE of
    the corrected hand, which is what contact and retargeting consume. Means
    over no valid frame are None.

    Args:
        joints_before: (T, 21, 3) estimator joints, camera frame, metres.
        joints_after: (T, 21, 3) corrected joints, camera frame, metres.
        joints_gt: (T, 21, 3) true joints, camera frame, metres (NaN = unannotated).
        valid_before: (T,) bool or None (all finite frames).
        valid_after: (T,) bool or None (all finite frames).

    Returns:
        root_err_mm_before, root_err_mm_after, mpjpe_mm.
    """
    before = as_array(joints_before, "joints_before", (None, 21, 3))
    after = as_array(joints_after, "joints_after", (None, 21, 3))
    gt = as_array(joints_gt, "joints_gt", (None, 21, 3))
    same_shape(before, gt, "joints_before and joints_gt")
    same_shape(after, gt, "joints_after and joints_gt")
    ok_b = _frames(before, gt, valid_before, "valid_before")
    ok_a = _frames(after, gt, valid_after, "valid_after")

    def mm(x: float | None) -> float | None:
        return None if x is None else 1000.0 * x

    return {
        "root_err_mm_before": mm(mean_or_none(root_errors_m(before[ok_b], gt[ok_b]))),
        "root_err_mm_after": mm(mean_or_none(root_errors_m(after[ok_a], gt[ok_a]))),
        "mpjpe_mm": mm(mpjpe_m(after, gt, ok_a, root_relative=False)),
    }
