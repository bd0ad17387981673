"""What a tracker says about one frame: a pose or an honest 'not tracked', with why and how sure."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class TrackStatus(IntEnum):
    """Per-frame status written to track_object/status.npy (int8)."""

    INITIALIZED = 0   # the canonical object frame was defined here
    TRACKED = 1       # pose estimated from this frame's observation
    RELOCALIZED = 2   # tracking was lost and this frame was matched back against the memory pool
    INTERPOLATED = 3  # not observable (hidden); pose interpolated between the tracked frames around it
    LOST = 4          # no usable observation (empty mask, no depth): no pose
    REJECTED = 5      # an estimate existed but failed the checks (pose jump, residual, support): no pose

    @property
    def has_pose(self) -> bool:
        return self in (TrackStatus.INITIALIZED, TrackStatus.TRACKED, TrackStatus.RELOCALIZED,
                        TrackStatus.INTERPOLATED)

    @property
    def observed(self) -> bool:
        """The pose comes from this frame's own observation."""
        return self in (TrackStatus.INITIALIZED, TrackStatus.TRACKED, TrackStatus.RELOCALIZED)


@dataclass
class FrameResult:
    """One frame's tracking outcome.

    Attributes:
        pose: (4,4) object(canonical)-to-camera, metres; None when the status has no pose.
        status: see TrackStatus.
        residual_mm: robust RMS of the dense geometric residual at the solution, millimetres (NaN without one).
        inlier_ratio: fraction of the frame's dense points within the inlier gate at the solution, 0-1.
        confidence: 0-1 summary used downstream (0 for frames without a pose).
        matches: feature correspondences behind the coarse pose (0 for methods without features).
        reason: why the frame has no pose of its own ("" for observed frames): one of REASONS; an INTERPOLATED
            frame keeps the reason it was not observed.
    """

    pose: np.ndarray | None
    status: TrackStatus
    residual_mm: float = float("nan")
    inlier_ratio: float = 0.0
    confidence: float = 0.0
    matches: int = 0
    reason: str = ""


# Why a frame was not tracked (FrameResult.reason; track_report.npz stores the index into this tuple, -1 = none).
REASONS = ("no_object", "not_initialized", "no_consensus", "no_relocalization", "high_residual", "low_inliers", "pose_jump",
           "little_visible", "seen_through")
