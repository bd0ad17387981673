"""Object 6-DoF pose metrics: rotation/translation error, ADD, ADD-S and their AUC.

Poses are object-to-camera, (T, 4, 4), metres; model points are (N, 3) in the
object frame, metres. The AUC is the YCB-Video one (PoseCNN's toolbox, also
used by BundleTrack and FoundationPose): the area under the accuracy-threshold
curve over [0, max_distance], in percent.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from egoaero.geometry import se3, so3
from egoaero.metrics._checks import as_array, finite_frames, frame_mask, mean_or_none, same_shape


def rotation_errors_deg(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Geodesic angle between predicted and true object rotations.

    Args:
        pred: (T, 4, 4) predicted object-to-camera poses.
        gt: (T, 4, 4) true object-to-camera poses.

    Returns:
        (T,) errors in degrees, in [0, 180].
    """
    return np.rad2deg(so3.geodesic_distance(se3.rotation(pred), se3.rotation(gt)))


def translation_errors_m(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Distance between predicted and true object origins in the camera frame.

    Args:
        pred: (T, 4, 4) predicted object-to-camera poses.
        gt: (T, 4, 4) true object-to-camera poses.

    Returns:
        (T,) errors in metres.
    """
    return np.linalg.norm(se3.translation(pred) - se3.translation(gt), axis=-1)


def add_distances(pred: np.ndarray, gt: np.ndarray, model_points: np.ndarray) -> np.ndarray:
    """ADD: mean distance between corresponding model points under the two poses.

    Args:
        pred: (T, 4, 4) predicted object-to-camera poses.
        gt: (T, 4, 4) true object-to-camera poses.
        model_points: (N, 3) object-frame points, metres.

    Returns:
        (T,) ADD per frame, metres.
    """
    diff = se3.transform_points(pred, model_points) - se3.transform_points(gt, model_points)
    return np.linalg.norm(diff, axis=-1).mean(axis=-1)


def adds_distances(pred: np.ndarray, gt: np.ndarray, model_points: np.ndarray) -> np.ndarray:
    """ADD-S: mean distance from each true-pose model point to the nearest predicted-pose one.

    Computed in the predicted object frame (one k-d tree over the model points):
    ``min_j ||T_gt x_i - T_pred x_j|| = min_j ||T_pred^-1 T_gt x_i - x_j||`` for
    rigid poses.

    Args:
        pred: (T, 4, 4) predicted object-to-camera poses.
        gt: (T, 4, 4) true object-to-camera poses.
        model_points: (N, 3) object-frame points, metres.

    Returns:
        (T,) ADD-S per frame, metres.
    """
    model_points = np.asarray(model_points, dtype=float)
    tree = cKDTree(model_points)
    relative = se3.inverse(pred) @ np.asarray(gt, dtype=float)
    out = np.empty(relative.shape[0])
    # Frame by frame keeps memory at N points regardless of sequence length.
    for i, T_rel in enumerate(relative):
        d, _ = tree.query(se3.transform_points(T_rel, model_points))
        out[i] = d.mean()
    return out


def auc_voc(distances: np.ndarray, *, max_distance: float) -> float:
    """Area under the accuracy-threshold curve, YCB-Video style (VOC-AP integration).

    Sort the per-frame distances, precision_k = k / n; keep the distances below
    ``max_distance``; pad with (0, 0) and (max_distance, last precision); take
    the monotone envelope and sum the step areas at the right-hand precision;
    divide by ``max_distance``. Non-finite distances (failed frames) count in
    ``n`` but never below the threshold.

    Args:
        distances: (n,) per-frame distances, metres (inf/NaN = failure).
        max_distance: upper end of the threshold range, metres (0.1 in the
            YCB-Video protocol).

    Returns:
        AUC in percent, in [0, 100].
    """
    if not max_distance > 0.0:
        raise ValueError(f"max_distance must be positive, got {max_distance}")
    d = np.asarray(distances, dtype=float).reshape(-1)
    if d.size == 0:
        raise ValueError("AUC of an empty distance list is undefined")
    d = np.sort(np.where(np.isnan(d), np.inf, d))
    precision = np.arange(1, d.size + 1) / d.size
    keep = d < max_distance
    if not keep.any():
        return 0.0
    rec = np.concatenate([[0.0], d[keep], [max_distance]])
    prec = precision[keep]
    pre = np.maximum.accumulate(np.concatenate([[0.0], prec, [prec[-1]]]))
    step = np.nonzero(rec[1:] != rec[:-1])[0] + 1
    area = np.sum((rec[step] - rec[step - 1]) * pre[step])
    return float(100.0 * area / max_distance)


def object_metrics(
    pred: np.ndarray,
    gt: np.ndarray,
    model_points: np.ndarray,
    *,
    valid: np.ndarray | None,
    auc_max_distance: float,
) -> dict[str, float | None]:
    """The contract's object block.

    Every frame of the sequence counts. A frame whose prediction is missing
    (``valid`` False or any non-finite entry in ``pred``) is a failure: it
    enters the AUCs with infinite distance (so lowers them) and is excluded
    from the means (which describe the frames that were tracked). A mean over
    no frames is None.

    Args:
        pred: (T, 4, 4) predicted object-to-camera poses, metres.
        gt: (T, 4, 4) true object-to-camera poses, metres (all finite).
        model_points: (N, 3) object-frame points, metres.
        valid: (T,) bool, frames with a prediction; None = all finite frames.
        auc_max_distance: AUC threshold range, metres.

    Returns:
        rot_err_deg_mean, trans_err_mm_mean, add_auc, adds_auc (percent),
        add_mean_mm, adds_mean_mm.
    """
    pred = as_array(pred, "pred", (None, 4, 4))
    gt = as_array(gt, "gt", (None, 4, 4))
    same_shape(pred, gt, "pred and gt")
    model_points = as_array(model_points, "model_points", (None, 3))
    if model_points.shape[0] == 0:
        raise ValueError("model_points is empty")
    if pred.shape[0] == 0:
        raise ValueError("no frames to evaluate")
    if not np.isfinite(gt).all():
        raise ValueError("gt poses must be finite in every frame")
    ok = frame_mask(valid, pred.shape[0], "valid") & finite_frames(pred)

    add = np.full(pred.shape[0], np.inf)
    adds = np.full(pred.shape[0], np.inf)
    add[ok] = add_distances(pred[ok], gt[ok], model_points)
    adds[ok] = adds_distances(pred[ok], gt[ok], model_points)
    rot = rotation_errors_deg(pred[ok], gt[ok])
    trans = translation_errors_m(pred[ok], gt[ok])

    def mm(x: float | None) -> float | None:
        return None if x is None else 1000.0 * x

    return {
        "rot_err_deg_mean": mean_or_none(rot),
        "trans_err_mm_mean": mm(mean_or_none(trans)),
        "add_auc": auc_voc(add, max_distance=auc_max_distance),
        "adds_auc": auc_voc(adds, max_distance=auc_max_distance),
        "add_mean_mm": mm(mean_or_none(add[ok])),
        "adds_mean_mm": mm(mean_or_none(adds[ok])),
    }
