"""The hand as a motion prior for a grasped object.

While the hand carries the object, the object moves rigidly with the palm. Across a stretch where the object is
hidden (the other forearm passing in front) or turns to views the memory pool has never seen, the palm's rigid
motion from the (depth-corrected) hand track predicts where the object went — a starting point for the pose
graph, never a result by itself: the frame is accepted only if its own depth agrees with the object field there.

The palm's rigid motion is the Kabsch fit between its five rigid keypoints (wrist and the four finger MCPs) at
two frames, in the camera frame, each frame's keypoints averaged with its neighbours' (the estimator's jitter);
a per-sequence depth bias of the estimator cancels in that relative motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.geometry import se3
from egoaero.geometry.align import kabsch
from egoaero.object.motion import HeadMotion

PALM_KEYPOINTS = (0, 5, 9, 13, 17)  # wrist, index/middle/ring/little MCP (MANO keypoint order)


@dataclass(frozen=True)
class HandPriorConfig:
    """conf/tracker/default.yaml `hand_prior`."""

    enabled: bool = True
    smooth_frames: int = 1          # the palm's keypoints averaged over this many frames either side
    window: int = 6                 # recent tracked frames that must show the object moving with the palm
    carried_mm: float = 15.0        # ... its origin within this distance of where the palm carried it ...
    carried_ratio: float = 0.35     # ... or within this share of how far the palm carried it (the estimator's
                                    # error grows with the motion it measures)
    release_after: int = 2          # consecutive failed tests that end a carry (one noisy frame does not)
    min_motion_mm: float = 10.0     # the palm must carry the object's origin this far through the world over the
                                    # window (else: not informative)


class HandMotionPrior:
    """Palm motion of a hand track and the test of whether the object is being carried."""

    def __init__(self, joints: np.ndarray, valid: np.ndarray, cfg: HandPriorConfig) -> None:
        """
        Args:
            joints: (T,21,3) hand keypoints, camera frame, metres (MANO keypoint order).
            valid: (T,) bool frames where the estimator found the hand.
        """
        palm = np.asarray(joints, float)[:, PALM_KEYPOINTS]
        self.valid = np.asarray(valid, bool) & np.isfinite(palm).all(axis=(1, 2))
        self.palm = _smoothed(palm, self.valid, cfg.smooth_frames)
        self.cfg = cfg

    def has(self, frame: int) -> bool:
        """Does the track have the hand at `frame`?"""
        return 0 <= frame < len(self.valid) and bool(self.valid[frame])

    def motion(self, a: int, b: int) -> np.ndarray | None:
        """(4,4) rigid motion of the palm from frame a to frame b, camera frame (p_b = M p_a); None if either
        frame has no hand."""
        if not (self.has(a) and self.has(b)):
            return None
        R, t = kabsch(self.palm[a], self.palm[b])
        return se3.make_pose(R, t)

    def propagate(self, pose: np.ndarray, a: int, b: int) -> np.ndarray | None:
        """The (4,4) object-to-camera pose at frame b of an object carried from its pose at frame a."""
        M = self.motion(a, b)
        return None if M is None else M @ pose

    def carried(self, history: list[tuple[int, np.ndarray]], head: HeadMotion | None = None) -> bool | None:
        """Do the recent tracked (frame, object-to-camera pose) pairs show the object moving with the palm? None
        where they cannot tell: no hand at two of them, or a palm that would have carried the object by less than
        min_motion_mm (a hand holding it still, as much as one resting beside it).

        Judged by where the palm carried the object's origin, not by its rotation: the rotation of a symmetric
        or textureless object is what its own observations cannot tell, and where the hand is needed most.
        Motion is measured in the world (`head`: stage ego_motion's camera motion; None: a still head): seen from
        a moving head, a hand reaching for a standing object moves with it, as does everything else in view."""
        cfg = self.cfg
        # The estimator misses the hand in short runs: judge by the recent frames that have it.
        recent = [(f, T) for f, T in history[-cfg.window:] if self.has(f)]
        if len(recent) < 2:
            return None
        (a, Ta), (b, Tb) = recent[0], recent[-1]
        M = self.motion(a, b)
        if M is None:
            return None
        still = (head or HeadMotion()).moved(Ta, a, b)[:3, 3]  # where the origin is seen had nobody moved it
        pred = (M @ Ta)[:3, 3]
        # How far the palm would have carried the origin through the world: its turn counts, the lever arm from
        # the palm to the origin (a handle swung by the wrist moves farther than the palm does).
        travel = float(np.linalg.norm(pred - still)) * 1e3
        if travel < cfg.min_motion_mm:
            return None
        miss = float(np.linalg.norm(pred - Tb[:3, 3])) * 1e3
        # The palm must also explain the object's motion better than "it stayed where it was": a hand
        # reaching for a standing object moves past it by little more than the tolerance.
        stayed = float(np.linalg.norm(still - Tb[:3, 3])) * 1e3
        return miss <= max(cfg.carried_mm, cfg.carried_ratio * travel) and miss < stayed


def _smoothed(palm: np.ndarray, valid: np.ndarray, half: int) -> np.ndarray:
    """(T,5,3) palm keypoints, each valid frame's the mean over the valid frames within `half` frames of it.

    A monocular estimator's root orientation jitters from frame to frame by degrees, independently of the hand's
    real motion: the palm's motion between two single frames carries both frames' jitter, a lever arm away from
    the object's origin. Averaging a few neighbours (the whole track is known: the stage runs offline) trades it
    for a lag of a fraction of a frame's motion. Frames without a hand keep their (unused) values."""
    if half <= 0:
        return palm
    T = len(palm)
    filled = np.where(valid[:, None, None], palm, 0.0)
    # Windowed sums of the keypoints and of the valid flags via cumulative sums: one pass, any window.
    csum = np.concatenate([np.zeros((1,) + palm.shape[1:]), np.cumsum(filled, axis=0)])
    ccount = np.concatenate([[0], np.cumsum(valid)])
    lo, hi = np.clip(np.arange(T) - half, 0, T), np.clip(np.arange(T) + half + 1, 0, T)
    count = (ccount[hi] - ccount[lo]).astype(float)
    out = palm.copy()
    out[valid] = (csum[hi] - csum[lo])[valid] / count[valid, None, None]
    return out
