"""Coarse pose initialisation: 2D features on the visible object, lifted to 3D, and a RANSAC rigid fit.

Every correspondence is expressed as (point in the current camera frame, point in the canonical object frame):
a match to the previous frame or to a memory-pool keyframe carries that frame's pose, so matches to all of
them vote in one RANSAC for the object-to-camera pose of the current frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egoaero.geometry.align import kabsch, kabsch_batched
from egoaero.geometry.se3 import inverse, make_pose
from egoaero.object.observation import ObjectObservation


@dataclass(frozen=True)
class CoarseConfig:
    """Feature and RANSAC settings (conf/tracker/default.yaml `coarse`)."""

    features: str = "sift"        # sift | orb  (sift measured better on the rendered and low-texture objects)
    max_features: int = 400
    ratio: float = 0.8            # Lowe's ratio test
    ransac_iterations: int = 1000
    inlier_mm: float = 5.0        # BundleTrack: 5 mm
    normal_deg: float = 30.0      # BundleTrack: 30 degrees
    min_inliers: int = 8
    min_inlier_fraction: float = 0.25  # of one reference frame's matches: on a featureless or symmetric surface
                                       # random matches can still fit a rigid motion, but only a small share
    seed: int = 0


@dataclass
class FrameFeatures:
    """Keypoints of one observation that have valid depth, lifted to 3D.

    Attributes:
        descriptors: (M,D) float32 (SIFT) or uint8 (ORB).
        points: (M,3) camera-frame points of the keypoints, metres.
        normals: (M,3) camera-frame unit normals.
    """

    descriptors: np.ndarray
    points: np.ndarray
    normals: np.ndarray

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def in_object_frame(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M,3) points and (M,3) normals mapped to the canonical object frame by the (4,4) object-to-camera
        `pose` of the frame they were seen in."""
        inv = inverse(pose)
        return self.points @ inv[:3, :3].T + inv[:3, 3], self.normals @ inv[:3, :3].T


@dataclass
class CoarseEstimate:
    """A RANSAC pose with its support.

    Attributes:
        pose: (4,4) object-to-camera, metres; None when no hypothesis had min_inliers support.
        inliers: number of correspondences consistent with the pose.
        matches: number of correspondences RANSAC saw.
    """

    pose: np.ndarray | None
    inliers: int
    matches: int


class FeatureMatcher:
    """Detects and matches the configured 2D features (OpenCV) on observations."""

    def __init__(self, cfg: CoarseConfig, sift_contrast: float = 0.04) -> None:
        """sift_contrast: SIFT's contrastThreshold (OpenCV's default 0.04; low-contrast scenes such as a wooden
        table top need ~0.01 for enough keypoints)."""
        self.cfg = cfg
        if cfg.features == "sift":
            self._detector = cv2.SIFT_create(nfeatures=cfg.max_features, contrastThreshold=sift_contrast)
            self._matcher = cv2.BFMatcher(cv2.NORM_L2)
        elif cfg.features == "orb":
            self._detector = cv2.ORB_create(nfeatures=cfg.max_features, edgeThreshold=15, patchSize=15)
            self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        else:
            raise ValueError(f"tracker.coarse.features must be sift or orb, got {cfg.features!r}")

    def extract(self, obs: ObjectObservation) -> FrameFeatures:
        """Features of the observation's valid object pixels (cached on the observation)."""
        if isinstance(obs.features, FrameFeatures):
            return obs.features
        empty = FrameFeatures(np.zeros((0, 128), np.float32), np.zeros((0, 3)), np.zeros((0, 3)))
        if obs.empty:
            obs.features = empty
            return empty
        uv, desc = self.detect(obs.gray, obs.valid)
        if desc is None:
            obs.features = empty
            return empty
        cols = np.clip(np.round(uv[:, 0]).astype(int), 0, obs.valid.shape[1] - 1)
        rows = np.clip(np.round(uv[:, 1]).astype(int), 0, obs.valid.shape[0] - 1)
        ok = obs.valid[rows, cols]
        feats = FrameFeatures(desc[ok], obs.points[rows[ok], cols[ok]].astype(float),
                              obs.normals[rows[ok], cols[ok]].astype(float))
        obs.features = feats
        return feats

    def detect(self, gray: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Keypoints of an (H,W) uint8 image inside the (H,W) bool mask: (M,2) pixel positions (u, v) and their
        (M,D) descriptors (None when there are none)."""
        keypoints, desc = self._detector.detectAndCompute(gray, mask.astype(np.uint8) * 255)
        if desc is None or not keypoints:
            return np.zeros((0, 2)), None
        return np.array([k.pt for k in keypoints]), desc

    def match(self, query: FrameFeatures, train: FrameFeatures) -> np.ndarray:
        """(P,2) index pairs (query, train) passing the ratio test and mutual best-match check."""
        if len(query) < 2 or len(train) < 2:
            return np.zeros((0, 2), np.int64)
        knn = self._matcher.knnMatch(query.descriptors, train.descriptors, k=2)
        pairs = [(m[0].queryIdx, m[0].trainIdx) for m in knn
                 if len(m) == 2 and m[0].distance < self.cfg.ratio * m[1].distance]
        if not pairs:
            return np.zeros((0, 2), np.int64)
        pairs_arr = np.array(pairs, np.int64)
        # Mutual check: a train feature claimed by several queries keeps only its best one.
        back = self._matcher.match(train.descriptors[pairs_arr[:, 1]], query.descriptors)
        keep = np.array([b.trainIdx == q for b, q in zip(back, pairs_arr[:, 0])])
        return pairs_arr[keep]


def _support_needed(inlier: np.ndarray, groups: np.ndarray | None, cfg: CoarseConfig) -> bool:
    """Whether a consensus set (N,) bool has the support to be trusted: min_inliers among the reference frames
    at least min_inlier_fraction of whose matches agree.

    The share is per reference because matches to the memory frames of other views are mostly wrong even when
    the pose is right: pooled, they would dilute a clear consensus with the previous frame below the threshold."""
    if groups is None:
        return bool(inlier.sum() >= cfg.min_inliers and inlier.mean() >= cfg.min_inlier_fraction)
    matches = np.bincount(groups)
    hits = np.bincount(groups, weights=inlier, minlength=len(matches))
    supporting = hits >= cfg.min_inlier_fraction * np.maximum(matches, 1)
    return bool(hits[supporting].sum() >= cfg.min_inliers)


def ransac_pose(camera_points: np.ndarray, camera_normals: np.ndarray, object_points: np.ndarray,
                object_normals: np.ndarray, cfg: CoarseConfig, rng: np.random.Generator,
                groups: np.ndarray | None = None) -> CoarseEstimate:
    """Object-to-camera pose from 3D-3D correspondences by 3-point RANSAC (Kabsch), scored by inlier count.

    Args:
        camera_points: (N,3) current-frame points, camera frame, metres.
        camera_normals: (N,3) their unit normals, camera frame.
        object_points: (N,3) the corresponding points in the canonical object frame, metres.
        object_normals: (N,3) their unit normals, object frame.
        groups: (N,) int reference frame each correspondence comes from (None: one reference).
    """
    n = camera_points.shape[0]
    if n < max(cfg.min_inliers, 3):
        return CoarseEstimate(None, 0, n)
    tol = cfg.inlier_mm * 1e-3
    cos_tol = np.cos(np.radians(cfg.normal_deg))
    samples = rng.integers(0, n, size=(cfg.ransac_iterations, 3))
    distinct = (samples[:, 0] != samples[:, 1]) & (samples[:, 0] != samples[:, 2]) & (samples[:, 1] != samples[:, 2])
    samples = samples[distinct]
    src, dst = object_points[samples], camera_points[samples]
    # Degenerate (near-collinear or tiny) triangles give arbitrary rotations about their axis.
    area = np.linalg.norm(np.cross(src[:, 1] - src[:, 0], src[:, 2] - src[:, 0]), axis=1)
    keep = area > (2 * tol) ** 2
    if not keep.any():
        return CoarseEstimate(None, 0, n)
    R, t = kabsch_batched(src[keep], dst[keep])
    residual = np.linalg.norm(np.einsum("bij,nj->bni", R, object_points) + t[:, None] - camera_points, axis=2)
    normal_ok = np.einsum("bij,nj,ni->bn", R, object_normals, camera_normals) > cos_tol
    inlier = (residual < tol) & normal_ok
    counts = inlier.sum(axis=1)
    score = counts - np.where(inlier, residual / tol, 0.0).sum(axis=1) * 1e-3  # ties: tighter fit wins
    best = int(np.argmax(score))
    if not _support_needed(inlier[best], groups, cfg):
        return CoarseEstimate(None, int(counts[best]), n)
    mask = inlier[best]
    T = make_pose(R[best], t[best])
    for _ in range(2):  # refit on the consensus set, then re-collect it
        R_fit, t_fit = kabsch(object_points[mask], camera_points[mask])
        T = make_pose(R_fit, t_fit)
        res = np.linalg.norm(object_points @ R_fit.T + t_fit - camera_points, axis=1)
        n_ok = np.einsum("ij,nj,ni->n", R_fit, object_normals, camera_normals) > cos_tol
        new_mask = (res < tol) & n_ok
        if not _support_needed(new_mask, groups, cfg):
            break
        mask = new_mask
    return CoarseEstimate(T, int(mask.sum()), n)
