"""The keyframe memory pool P: reliable, view-complementary past observations (paper, appendix).

    q_t    = α_v A_t + α_d R_t^D + α_θ C_t^θ - α_h H_t^occ          (insertion only above a threshold
                                                                   and with new view coverage)
    s(k,t) = β_o Overlap(F_k, F_t) - β_r d_R(R_k, R̃_t) + β_q q_k    (top-K selection for the local graph)

Memory is bounded by `max_keyframes`: each keyframe holds a cropped observation, its features and the cached
feature matches to the other keyframes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from egoaero.geometry import se3, so3
from egoaero.object.coarse import FeatureMatcher, FrameFeatures
from egoaero.object.observation import ObjectObservation


@dataclass(frozen=True)
class MemoryPoolConfig:
    """conf/tracker/default.yaml `memory_pool`."""

    alpha_v: float = 1.0          # visible area A_t (relative to the largest seen), 0-1
    alpha_d: float = 0.5          # valid-depth ratio R_t^D, 0-1
    alpha_theta: float = 0.5      # view complementarity C_t^θ, 0-1 (saturates at complementarity_deg)
    alpha_h: float = 1.0          # hand occlusion H_t^occ, 0-1
    insert_threshold: float = 0.5     # q of a grasped frame: ~0.45 area + 0.5 depth + 0.1 view - 0.35 hand
    min_view_deg: float = 5.0     # BundleTrack: a new keyframe is >= 5 deg from every keyframe
    complementarity_deg: float = 20.0
    beta_o: float = 1.0
    beta_r: float = 0.5           # per radian
    beta_q: float = 0.2
    top_k: int = 8
    max_keyframes: int = 40
    overlap_depth_mm: float = 15.0
    match_consistency_mm: float = 5.0  # cached keyframe-keyframe matches must agree with the poses this well


@dataclass
class Keyframe:
    """A memory frame F_k = {I_k, D_k, M_k^O, M_k^H, P_k^C, T_k, q_k} (the crop holds I, D, masks and P^C).

    Attributes:
        frame: its index in the sequence.
        pose: (4,4) optimised object-to-camera pose, metres (refined again when it joins a local graph).
        view: (3,) unit viewing direction (camera optical axis) in the canonical object frame.
        fixed: it defines the canonical frame and is never moved.
    """

    frame: int
    obs: ObjectObservation
    features: FrameFeatures
    pose: np.ndarray
    quality: float
    fixed: bool = False

    @property
    def view(self) -> np.ndarray:
        return view_direction(self.pose)


def view_direction(pose: np.ndarray) -> np.ndarray:
    """(3,) the camera's optical axis in the object frame for an object-to-camera (4,4) pose. Comparing these
    ignores roll about the optical axis, which shows no new surface (BundleTrack's rule)."""
    return pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(b @ a, -1.0, 1.0)))


@dataclass
class MemoryPool:
    """The pool P with its scoring, selection and bounded storage."""

    cfg: MemoryPoolConfig
    keyframes: list[Keyframe] = field(default_factory=list)
    # Cached correspondences between keyframes (by frame index): (points in a's camera, points in b's camera).
    pair_matches: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    reference_area: int = 0

    def __len__(self) -> int:
        return len(self.keyframes)

    def views(self) -> np.ndarray:
        """(P,3) viewing directions of the keyframes, object frame."""
        return np.stack([k.view for k in self.keyframes]) if self.keyframes else np.zeros((0, 3))

    def median_surface_area(self) -> float:
        """Median visible surface of the keyframes' observations, m² (0 for an empty pool): how much of the
        object a good view shows."""
        return float(np.median([k.obs.surface_area for k in self.keyframes])) if self.keyframes else 0.0

    def min_view_angle_deg(self, pose: np.ndarray) -> float:
        """Smallest angle between this pose's viewing direction and every keyframe's (inf for an empty pool)."""
        if not self.keyframes:
            return float("inf")
        return float(_angle_deg(view_direction(pose), self.views()).min())

    def quality(self, obs: ObjectObservation, pose: np.ndarray) -> float:
        """q_t of an observation at a (4,4) object-to-camera pose."""
        cfg = self.cfg
        self.reference_area = max(self.reference_area, obs.area)
        area = obs.area / max(self.reference_area, 1)
        complement = min(self.min_view_angle_deg(pose) / cfg.complementarity_deg, 1.0)
        return float(cfg.alpha_v * area + cfg.alpha_d * obs.depth_ratio + cfg.alpha_theta * complement
                     - cfg.alpha_h * obs.hand_occlusion)

    def should_insert(self, quality: float, pose: np.ndarray) -> bool:
        return quality >= self.cfg.insert_threshold and self.min_view_angle_deg(pose) >= self.cfg.min_view_deg

    def insert(self, keyframe: Keyframe, matcher: FeatureMatcher) -> None:
        """Add a keyframe, caching its feature matches to every other keyframe; evict when full."""
        if len(self.keyframes) >= self.cfg.max_keyframes:
            self._evict()
        for other in self.keyframes:
            pair = self._consistent_matches(keyframe, other, matcher)
            if pair is not None:
                self.pair_matches[(keyframe.frame, other.frame)] = pair
        self.keyframes.append(keyframe)

    def _consistent_matches(self, a: Keyframe, b: Keyframe, matcher: FeatureMatcher
                            ) -> tuple[np.ndarray, np.ndarray] | None:
        idx = matcher.match(a.features, b.features)
        if len(idx) < 3:
            return None
        xa, _ = a.features.in_object_frame(a.pose)
        xb, _ = b.features.in_object_frame(b.pose)
        ok = np.linalg.norm(xa[idx[:, 0]] - xb[idx[:, 1]], axis=1) < self.cfg.match_consistency_mm * 1e-3
        if ok.sum() < 3:
            return None
        return a.features.points[idx[ok, 0]], b.features.points[idx[ok, 1]]

    def _evict(self) -> None:
        """Drop the keyframe whose view is most redundant (closest to another keyframe's), the lower-quality one of
        that closest pair; the canonical keyframe stays."""
        views = self.views()
        angles = np.degrees(np.arccos(np.clip(views @ views.T, -1.0, 1.0)))
        np.fill_diagonal(angles, np.inf)
        a, b = np.unravel_index(np.argmin(angles), angles.shape)
        candidates = [k for k in (a, b) if not self.keyframes[k].fixed]
        if not candidates:
            return
        drop = min(candidates, key=lambda k: self.keyframes[k].quality)
        frame = self.keyframes[drop].frame
        del self.keyframes[drop]
        self.pair_matches = {k: v for k, v in self.pair_matches.items() if frame not in k}

    def overlap(self, keyframe: Keyframe, obs: ObjectObservation, pose: np.ndarray) -> float:
        """Overlap(F_k, F_t): fraction of the keyframe's sampled surface points that, moved by the object-to-camera
        `pose` of the current frame, land on the current visible object at a consistent depth."""
        return float(self.overlaps([keyframe], obs, pose)[0])

    def overlaps(self, keyframes: list[Keyframe], obs: ObjectObservation, pose: np.ndarray) -> np.ndarray:
        """(P,) Overlap(F_k, F_t) of each of `keyframes`, all projected together (one set of array operations for
        the whole pool rather than one per keyframe)."""
        out = np.zeros(len(keyframes))
        points = [k.obs.sampled_points() for k in keyframes]
        counts = np.array([len(p) for p in points])
        if obs.empty or counts.sum() == 0:
            return out
        q = np.concatenate([p @ T[:3, :3].T + T[:3, 3] for p, T in
                            zip(points, pose @ se3.inverse(np.stack([k.pose for k in keyframes])))])
        owner = np.repeat(np.arange(len(keyframes)), counts)
        z = q[:, 2]
        front = z > 1e-6
        zs = np.where(front, z, 1)
        K = obs.K
        u = np.round(K[0, 0] * q[:, 0] / zs + K[0, 2]).astype(int)
        v = np.round(K[1, 1] * q[:, 1] / zs + K[1, 2]).astype(int)
        h, w = obs.valid.shape
        inside = np.flatnonzero(front & (u >= 0) & (v >= 0) & (u < w) & (v < h))
        ui, vi = u[inside], v[inside]
        hit = obs.valid[vi, ui] & (np.abs(obs.depth[vi, ui] - z[inside]) < self.cfg.overlap_depth_mm * 1e-3)
        hits = np.bincount(owner[inside], weights=hit, minlength=len(keyframes))
        has = counts > 0
        out[has] = hits[has] / counts[has]
        return out

    def selection_scores(self, obs: ObjectObservation, coarse_pose: np.ndarray) -> np.ndarray:
        """(P,) s(k,t) of every keyframe for the current observation at its coarse pose T̃_t."""
        cfg = self.cfg
        if not self.keyframes:
            return np.zeros(0)
        rotation = so3.geodesic_distance(np.stack([k.pose[:3, :3] for k in self.keyframes]), coarse_pose[:3, :3])
        quality = np.array([k.quality for k in self.keyframes])
        return (cfg.beta_o * self.overlaps(self.keyframes, obs, coarse_pose) - cfg.beta_r * rotation
                + cfg.beta_q * quality)

    def select(self, obs: ObjectObservation, coarse_pose: np.ndarray, k: int | None = None) -> list[Keyframe]:
        """K_t: the top-K keyframes by s(k,t), best first."""
        if not self.keyframes:
            return []
        scores = self.selection_scores(obs, coarse_pose)
        order = np.argsort(-scores, kind="stable")[: (self.cfg.top_k if k is None else k)]
        return [self.keyframes[i] for i in order]
