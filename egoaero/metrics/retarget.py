"""Retargeting metrics: robot vs human fingertip and keypoint position errors.

Positions are in one common frame (e.g. the table frame), metres; robot
keypoint k corresponds to human keypoint k.
"""

from __future__ import annotations

import numpy as np

from egoaero.metrics._checks import as_array, frame_mask, same_shape


def position_errors_m(
    robot: np.ndarray, human: np.ndarray, valid: np.ndarray | None = None
) -> np.ndarray:
    """Per-frame, per-point distances over valid frames.

    Args:
        robot: (T, K, 3) robot positions, metres.
        human: (T, K, 3) corresponding human positions, metres.
        valid: (T,) bool frames to use; None = all frames.

    Returns:
        (T_valid * K,) distances, metres.
    """
    robot = as_array(robot, "robot", (None, None, 3))
    human = as_array(human, "human", (None, None, 3))
    same_shape(robot, human, "robot and human")
    ok = frame_mask(valid, robot.shape[0], "valid")
    return np.linalg.norm(robot[ok] - human[ok], axis=-1).reshape(-1)


def _median_mm(x: np.ndarray) -> float | None:
    return 1000.0 * float(np.median(x)) if x.size else None


def retarget_metrics(
    robot_tips: np.ndarray,
    human_tips: np.ndarray,
    robot_keypoints: np.ndarray,
    human_keypoints: np.ndarray,
    *,
    valid: np.ndarray | None = None,
) -> dict[str, float | None]:
    """The contract's retarget block: medians over frames and points.

    Args:
        robot_tips: (T, 5, 3) robot fingertips (thumb..little), metres.
        human_tips: (T, 5, 3) human fingertips, metres.
        robot_keypoints: (T, K, 3) robot keypoints, metres.
        human_keypoints: (T, K, 3) human keypoints, metres.
        valid: (T,) bool frames to use; None = all frames.

    Returns:
        tip_err_mm_median, keypoint_err_mm_median (None over no frame).
    """
    as_array(robot_tips, "robot_tips", (None, 5, 3))
    return {
        "tip_err_mm_median": _median_mm(position_errors_m(robot_tips, human_tips, valid)),
        "keypoint_err_mm_median": _median_mm(
            position_errors_m(robot_keypoints, human_keypoints, valid)
        ),
    }
