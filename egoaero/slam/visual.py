"""Visual keyframe odometry on the static background.

Why a visual term beside KISS-ICP: a table-top view is mostly one plane, along which point-to-point ICP slides
(on the synthetic set KISS-ICP alone drifts 40-50 mm in 120 frames, even from perfect initial guesses 10-16 mm),
while the table's texture pins the motion down. Matching to a keyframe rather than to the previous frame keeps
the error from accumulating while the camera stays near the keyframe's view. The RANSAC is the tracker's
(egoaero.object.coarse): the same 3-point Kabsch hypotheses with distance and normal gates.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from egoaero.geometry.se3 import inverse
from egoaero.object.coarse import CoarseConfig, FeatureMatcher, FrameFeatures, ransac_pose
from egoaero.slam.config import VisualConfig
from egoaero.slam.static_scene import lift


@dataclass(frozen=True)
class VisualEstimate:
    """pose: (4,4) camera-to-world, metres, or None (not enough consensus); inliers, matches: counts."""

    pose: np.ndarray | None
    inliers: int
    matches: int


class VisualOdometry:
    def __init__(self, cfg: VisualConfig) -> None:
        self.cfg = cfg
        self.coarse = CoarseConfig(features=cfg.features, max_features=cfg.max_features, ratio=cfg.ratio,
                                   ransac_iterations=cfg.ransac_iterations, inlier_mm=cfg.inlier_mm,
                                   normal_deg=cfg.normal_deg, min_inliers=cfg.min_inliers,
                                   min_inlier_fraction=cfg.min_inlier_fraction, seed=cfg.seed)
        self.matcher = FeatureMatcher(self.coarse, sift_contrast=cfg.sift_contrast)
        self.rng = np.random.default_rng(cfg.seed)
        # The keyframe's features with points and normals in the world frame, and whether its pose was placed
        # visually (trusted) or by ICP through a stretch the features could not place.
        self.keyframe: FrameFeatures | None = None
        self.trusted = True
        # Earlier visually placed keyframes, newest last: after an ICP stretch the view is re-localised against
        # them, so a pose ICP slid on (a forearm filling the view) does not anchor every later frame.
        self.pool: deque[FrameFeatures] = deque(maxlen=cfg.keyframe_pool)

    def features(self, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, keep: np.ndarray) -> FrameFeatures:
        """Keypoints of the kept pixels with valid depth; points (M,3) and normals (M,3) in the camera frame."""
        uv, desc = self.matcher.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), keep)
        if desc is None:
            return FrameFeatures(np.zeros((0, 128), np.float32), np.zeros((0, 3)), np.zeros((0, 3)))
        ok, points, normals = lift(depth, K, keep, uv, self.cfg.normal_step_px)
        return FrameFeatures(desc[ok], points, normals)

    def _against(self, frame: FrameFeatures, keyframe: FrameFeatures) -> VisualEstimate:
        pairs = self.matcher.match(frame, keyframe)
        q, k = pairs[:, 0], pairs[:, 1]
        est = ransac_pose(frame.points[q], frame.normals[q], keyframe.points[k], keyframe.normals[k],
                          self.coarse, self.rng)
        # ransac_pose maps the reference (world) points into the current camera: world-to-camera.
        pose = None if est.pose is None else inverse(est.pose)
        return VisualEstimate(pose, est.inliers, len(pairs))

    def estimate(self, frame: FrameFeatures, plausible: Callable[[np.ndarray], bool]) -> VisualEstimate:
        """The frame's camera-to-world pose from its matches to the keyframe (None unless `plausible` accepts
        it); while the keyframe is ICP-placed, the trusted pool is tried first (newest first) and a keyframe that
        places the frame becomes current."""
        if self.keyframe is None:
            return VisualEstimate(None, 0, 0)
        if not self.trusted:
            for old in reversed(self.pool):
                est = self._against(frame, old)
                if est.pose is not None and plausible(est.pose):
                    self.keyframe, self.trusted = old, True
                    return est
        est = self._against(frame, self.keyframe)
        if est.pose is not None and not plausible(est.pose):
            return VisualEstimate(None, est.inliers, est.matches)
        return est

    def set_keyframe(self, frame: FrameFeatures, pose: np.ndarray, trusted: bool = True) -> None:
        """frame: camera-frame features; pose: (4,4) its camera-to-world pose; trusted: placed visually."""
        R, t = pose[:3, :3], pose[:3, 3]
        self.keyframe = FrameFeatures(frame.descriptors, frame.points @ R.T + t, frame.normals @ R.T)
        self.trusted = trusted
        if trusted:
            self.pool.append(self.keyframe)
