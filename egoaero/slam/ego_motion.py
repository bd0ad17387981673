"""The ego-motion pipeline: one object whose `track()` reads as the method (kiss-icp's pipeline style).

Per frame: keep the static background (depth in range, hand and object masked out), estimate the camera pose
against the visual keyframe, fall back to KISS-ICP on the depth scan when the features disagree or vanish, and
keep KISS-ICP's local map following the chosen pose so the fallback is always ready. `kiss_icp` is the depth-only
baseline: KISS-ICP with its constant-velocity guess for every frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from egoaero.geometry.se3 import interpolate, inverse
from egoaero.geometry.so3 import angle
from egoaero.slam.config import SlamConfig
from egoaero.slam.kiss import KissOdometry
from egoaero.slam.static_scene import scan, static_mask
from egoaero.slam.visual import VisualOdometry
from egoaero.timeline import gaps


class PoseSource(IntEnum):
    """Which estimator gave a frame's pose."""

    FIRST = 0    # the first frame defines the world
    VISUAL = 1   # visual keyframe odometry
    ICP = 2      # KISS-ICP (the depth scan against the local map)
    LOST = 3     # neither had data (the view was blocked): the last pose is held, to be bridged offline


@dataclass(frozen=True)
class CameraPose:
    """pose: (4,4) camera-to-world (world = the first camera frame), metres; source: PoseSource;
    inliers: visual RANSAC inliers (0 without a visual estimate); scan: (N,3) the static points registered,
    camera frame, metres."""

    pose: np.ndarray
    source: PoseSource
    inliers: int
    scan: np.ndarray

    @property
    def points(self) -> int:
        """The static scan size N."""
        return len(self.scan)


class EgoMotion:
    def __init__(self, cfg: SlamConfig, K: np.ndarray) -> None:
        self.cfg = cfg
        self.K = np.asarray(K, dtype=float)
        self.kiss = KissOdometry(cfg.kiss, cfg.scene)
        self.visual = VisualOdometry(cfg.visual) if cfg.method == "visual_kiss" else None
        self.frames = 0
        self.icp_run = 0  # consecutive frames the visual odometry could not place
        self.since_placed = 0  # frames since the last frame with a pose (1 = the previous one)

    def _plausible(self, pose: np.ndarray) -> bool:
        """The pose-jump gate against the last placed pose."""
        step = inverse(self.kiss.last_pose) @ pose
        n = max(self.since_placed, 1)
        return bool(np.linalg.norm(step[:3, 3]) <= self.cfg.gate.max_step_m * n
                    and np.degrees(angle(step[:3, :3])) <= self.cfg.gate.max_step_deg * n)

    def track(self, rgb: np.ndarray, depth: np.ndarray, hand_mask: np.ndarray | None = None,
              object_mask: np.ndarray | None = None) -> CameraPose:
        """The next frame's camera pose.

        Args:
            rgb: (H,W,3) uint8; depth: (H,W) metres, 0 = invalid; masks: (H,W) bool or None.
        """
        keep = static_mask(depth, self.cfg.scene, hand_mask, object_mask)
        points = scan(depth, self.K, keep, self.cfg.scene.stride)
        first = self.frames == 0
        self.frames += 1
        self.since_placed += 1
        if first:
            self.since_placed = 0
            self.kiss.accept(points, np.eye(4))
            if self.visual is not None:
                self.visual.set_keyframe(self.visual.features(rgb, depth, self.K, keep), np.eye(4))
            return CameraPose(np.eye(4), PoseSource.FIRST, 0, points)
        inliers = 0
        if self.visual is not None:
            features = self.visual.features(rgb, depth, self.K, keep)
            estimate = self.visual.estimate(features, self._plausible)
            inliers = estimate.inliers
            if estimate.pose is not None:
                self.icp_run = self.since_placed = 0
                self.kiss.accept(points, estimate.pose)
                if self.cfg.visual.keyframe_min_inliers <= inliers < self.cfg.visual.keyframe_inliers:
                    self.visual.set_keyframe(features, estimate.pose, trusted=self.visual.trusted)
                return CameraPose(estimate.pose, PoseSource.VISUAL, inliers, points)
        if len(points) < self.cfg.scene.min_points:
            return CameraPose(self.kiss.last_pose, PoseSource.LOST, inliers, points)
        guess = self.kiss.prediction()
        pose = self.kiss.register(points, guess, commit=False)
        if not self._plausible(pose):
            return CameraPose(self.kiss.last_pose, PoseSource.LOST, inliers, points)
        self.kiss.accept(points, pose)
        self.since_placed = 0
        if self.visual is not None:
            # The keyframe is kept through short visual failures (occlusion, blur) so the view can be
            # re-localised against it; only a long ICP-only stretch means the camera has moved on to a new view.
            self.icp_run += 1
            if self.icp_run >= self.cfg.visual.relocalize_frames and len(features) >= self.cfg.visual.keyframe_inliers:
                self.visual.set_keyframe(features, pose, trusted=False)
                self.icp_run = 0
        return CameraPose(pose, PoseSource.ICP, inliers, points)


def bridge_gaps(poses: np.ndarray, source: np.ndarray, max_icp_run: int) -> np.ndarray:
    """Offline: stretches the visual odometry could not place are re-estimated by SE(3) interpolation between the
    visually placed frames around them (the head moves smoothly over a second, while depth-only ICP against a
    view half blocked by a forearm can slide by centimetres).

    Bridged: every LOST stretch between two placed frames, and ICP stretches of at most `max_icp_run` frames
    with visual (or first) frames on both sides. Longer ICP stretches keep their ICP poses; a LOST stretch at the
    end keeps the held pose.

    Args:
        poses: (T,4,4) camera-to-world; source: (T,) PoseSource values. Returns a new (T,4,4) array.
    """
    out = poses.copy()

    def bridge(a: int, b: int) -> None:
        out[a + 1:b] = interpolate(poses[a], poses[b], (np.arange(a + 1, b) - a) / (b - a))

    for a, b in gaps(source != PoseSource.LOST):  # LOST stretches between any two placed frames
        bridge(a, b)
    anchor = (source == PoseSource.VISUAL) | (source == PoseSource.FIRST)
    for a, b in gaps(anchor):  # short ICP(+LOST) stretches between visual anchors
        if (source[a + 1:b] == PoseSource.ICP).sum() <= max_icp_run:
            bridge(a, b)
    return out
