"""One frame's view of the object: the masked RGB-D region every tracker works on.

The observation is cropped to the object's region (plus a margin) so that a keyframe kept in the memory pool
costs tens of kilobytes, not a full 640x480 point map: the pool's memory is bounded by its size, not by T.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np
from scipy.spatial import cKDTree

from egoaero.geometry.camera import backproject, depth_to_points_and_normals, project
from egoaero.geometry.distance import distance_to_mask


@dataclass(frozen=True)
class ObservationConfig:
    """How a frame's object region is cut out (see conf/tracker/default.yaml `observation`)."""

    margin_px: int = 24          # crop margin around the object mask: room for projective association
    erode_px: int = 2            # mask erosion before back-projection: mixed depth pixels sit on mask borders
    hand_dilate_px: int = 3      # hand pixels (and this band around them) never count as object
    sliver_points: int = 60      # fewer valid points than this after the band and the erosion: cut again with
                                 # only the hand's own pixels removed and no erosion (an object seen between
                                 # fingers is slivers thinner than band + erosion)
    max_depth_jump: float = 0.03  # metres from the region's median depth: bled background/hand pixels
    hand_surface_mm: float = 6.0  # object-mask points this close to the depth-corrected hand mesh are the
                                  # hand's (bled into a ragged mask): never object points (0: off)
    sample_points: int = 600     # points per frame the dense pose-graph terms use
    scene_stride: int = 4        # SceneView: blocks of this many pixels square ...
    scene_margin_px: int = 8     # ... clear of the object and hand masks by this many pixels (ragged borders)


@dataclass(frozen=True)
class HandSurface:
    """Stage hand's depth-corrected hand mesh over a sequence, where observe() takes the hand's pixels from.

    Attributes:
        vertices: (T,V,3) mesh vertices per frame, camera frame, metres (may be memory-mapped).
        valid: (T,) bool frames whose mesh the estimator found (not interpolated across one of its gaps).
    """

    vertices: np.ndarray
    valid: np.ndarray

    def at(self, frame: int) -> np.ndarray | None:
        """(V,3) float64 vertices at `frame`, or None without a found hand there."""
        if not (0 <= frame < len(self.valid) and self.valid[frame]):
            return None
        v = np.asarray(self.vertices[frame], float)
        return v if np.isfinite(v).all() else None


@dataclass(frozen=True)
class SceneView:
    """The full frame outside the object and the hand, coarsely: a pose that puts the object's model over pixels
    showing the scene at or behind the model's depth says the camera saw through the object there. The crop the
    pose graph works in cannot tell: a tube slid along itself or turned end to end still fits the visible part,
    while its model reaches centimetres past the crop, onto the table.

    Attributes:
        depth: (H//s, W//s) float32 closest valid depth, metres, of each s x s pixel block of the full image clear
            of the object and hand masks (and of a margin around them); 0 for every other block.
        stride: s, pixels.
        K: (3,3) full-image intrinsics, pixels.
    """

    depth: np.ndarray
    stride: int
    K: np.ndarray

    def seen_through(self, points: np.ndarray, tol: float) -> float:
        """The share of the (N,3) camera-frame `points` (metres) in front of the camera and inside the image that
        land on a clear block whose depth is beyond theirs less `tol` metres (0 without such points). Points over
        the masks or behind a closer surface (an occluder) are not evidence either way."""
        uv, z = project(points, self.K)  # NaN for points behind the camera: never inside below
        u, v = uv[:, 0] // self.stride, uv[:, 1] // self.stride
        rows, cols = self.depth.shape
        inside = (u >= 0) & (v >= 0) & (u < cols) & (v < rows)
        if not inside.any():
            return 0.0
        d = self.depth[v[inside].astype(np.int64), u[inside].astype(np.int64)]
        return float(((d > 0) & (d > z[inside] - tol)).mean())


def scene_view(depth: np.ndarray, K: np.ndarray, occupied: np.ndarray, stride: int, margin_px: int) -> SceneView:
    """The SceneView of an (H,W) depth image (metres, 0 invalid) outside the (H,W) bool `occupied` pixels
    (object and hand masks), grown by margin_px (rounded up to whole blocks: the work is done on the block grid,
    a few hundredths of the pixels)."""
    H, W = depth.shape
    h, w = H // stride, W // stride
    # A min (max) filter of a block's size sampled at each block's anchor is the block's min (any): OpenCV's
    # filters do in well under a millisecond what a numpy reduction over the block axes takes milliseconds for.
    box = np.ones((stride, stride), np.uint8)
    at = (slice(stride // 2, h * stride, stride), slice(stride // 2, w * stride, stride))
    blocked = cv2.dilate(occupied.astype(np.uint8), box)[at].astype(bool)
    grow = -(-margin_px // stride)
    if grow > 0 and blocked.any():
        blocked = cv2.dilate(blocked.astype(np.uint8), _disk(grow)).astype(bool)
    # Invalid depth (0) must not be a block's closest: +inf for the minimum.
    d = np.where(depth > 0, depth, np.inf).astype(np.float32)
    closest = cv2.erode(d, box, borderType=cv2.BORDER_REPLICATE)[at]
    closest[blocked | ~np.isfinite(closest)] = 0.0
    return SceneView(closest, stride, np.asarray(K, float))


@dataclass
class ObjectObservation:
    """The object region of frame `index`, all arrays in the crop's pixel grid.

    Attributes:
        index: frame index in the sequence.
        offset: (row, col) of the crop's top-left pixel in the full image.
        K: (3,3) intrinsics of the crop (principal point shifted by the offset), pixels.
        image_size: full image (W, H).
        gray: (h,w) uint8 grey image of the crop (features).
        depth: (h,w) float32 depth, metres, 0 = invalid.
        points: (h,w,3) float32 camera-frame points, metres (zeros where invalid).
        normals: (h,w,3) float32 camera-frame unit normals facing the camera (zeros where invalid).
        object_mask: (h,w) bool, the given mask minus hand pixels (silhouette for E_mask).
        hand_mask: (h,w) bool, hand pixels (occluders: a model point projecting there is not penalised).
        valid: (h,w) bool, object pixels with valid depth and normal (back-projected observations).
        sample: (N,) flat indices into the crop of the points the dense terms use (deterministic subsample).
        area: visible object area, pixels (after removing the hand).
        depth_ratio: fraction of object pixels with valid depth, 0-1.
        hand_occlusion: hand pixels touching the object region / (object + those hand pixels), 0-1.
        scene: the full frame around the object (SceneView), None for an empty observation.
        bled: (h,w) bool object-mask pixels on the hand's surface (stage hand's mesh: the hand bled into a ragged
            mask; the depth filter cannot say, a large object's own depth spans more); None for an empty
            observation.
    """

    index: int
    offset: tuple[int, int]
    K: np.ndarray
    image_size: tuple[int, int]
    gray: np.ndarray
    depth: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    object_mask: np.ndarray
    hand_mask: np.ndarray
    valid: np.ndarray
    sample: np.ndarray
    area: int
    depth_ratio: float
    hand_occlusion: float
    scene: SceneView | None = field(default=None, repr=False)
    bled: np.ndarray | None = field(default=None, repr=False)
    features: object | None = field(default=None, repr=False)  # filled by the coarse stage (FrameFeatures)

    @property
    def empty(self) -> bool:
        return self.sample.size == 0

    # The derived arrays below are computed once per observation: a keyframe's observation takes part in the
    # pose graph of many frames, and every start of a frame. Read-only, so no caller can change them for others.

    def sampled_points(self) -> np.ndarray:
        """(N,3) float64 camera-frame points of the dense subsample, metres (read-only)."""
        return self._flat64[2]

    def sampled_normals(self) -> np.ndarray:
        """(N,3) float64 camera-frame normals of the dense subsample (read-only)."""
        return self._flat64[3]

    def flat_points_and_normals(self) -> tuple[np.ndarray, np.ndarray]:
        """(h*w,3) float64 camera-frame points, metres, and normals of every crop pixel, row-major (read-only)."""
        return self._flat64[0], self._flat64[1]

    @cached_property
    def _flat64(self) -> tuple[np.ndarray, ...]:
        points = self.points.reshape(-1, 3).astype(float)
        normals = self.normals.reshape(-1, 3).astype(float)
        return _read_only(points, normals, points[self.sample], normals[self.sample])

    @cached_property
    def silhouette(self) -> tuple[np.ndarray, np.ndarray]:
        """Distance (h,w) float32, pixels, from each crop pixel to the nearest pixel that may show the object
        (object mask or hand mask, the hand being an occluder), and its (h,w,2) image gradient (d/du, d/dv);
        read-only."""
        dist = distance_to_mask(self.object_mask | self.hand_mask)
        gv, gu = np.gradient(dist)
        return _read_only(dist, np.stack([gu, gv], axis=-1).astype(np.float32))

    @cached_property
    def surface_area(self) -> float:
        """Visible object surface, m²: the object pixels (hand removed) at the valid pixels' median depth, each
        z²/(fx·fy) (fronto-parallel). Unlike `area` it does not shrink with distance, so views of one object at any
        depth compare; unlike the valid pixels it keeps a thin object's border, which the erosion removes."""
        if not self.valid.any():
            return 0.0
        z = float(np.median(self.depth[self.valid]))
        return self.area * z * z / float(self.K[0, 0] * self.K[1, 1])

    def centroid(self) -> np.ndarray:
        """(3,) mean of the valid object points, camera frame, metres."""
        return self.points[self.valid].astype(float).mean(axis=0)

    def nbytes(self) -> int:
        """Bytes held by the observation's arrays, the derived ones computed so far included."""
        own = (self.gray, self.depth, self.points, self.normals, self.object_mask, self.hand_mask, self.valid,
               self.sample) + (() if self.scene is None else (self.scene.depth,)) + (
                   () if self.bled is None else (self.bled,))
        derived = [a for name in ("_flat64", "silhouette") for a in self.__dict__.get(name, ())]
        return sum(a.nbytes for a in (*own, *derived))


def _read_only(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """The arrays, marked read-only: cached on an observation, they are shared by every caller."""
    for a in arrays:
        a.flags.writeable = False
    return arrays


def even_stride(n: int, k: int) -> np.ndarray:
    """(min(k, n),) int64 indices into range(n) at an even stride: a deterministic, uniform subsample."""
    return np.linspace(0, n - 1, min(k, n)).round().astype(np.int64)


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def empty_observation(index: int, image_size: tuple[int, int], K: np.ndarray) -> ObjectObservation:
    """An observation without any object pixels (empty or missing mask)."""
    z2, z3 = np.zeros((0, 0), np.float32), np.zeros((0, 0, 3), np.float32)
    zb = np.zeros((0, 0), bool)
    return ObjectObservation(index, (0, 0), np.asarray(K, float), image_size, np.zeros((0, 0), np.uint8), z2, z3,
                             z3, zb, zb, zb, np.zeros(0, np.int64), 0, 0.0, 0.0)


def observe(index: int, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, object_mask: np.ndarray | None,
            hand_mask: np.ndarray | None, cfg: ObservationConfig, hand_points: np.ndarray | None = None
            ) -> ObjectObservation:
    """Cut frame `index`'s object region out of the full RGB-D frame.

    Args:
        rgb: (H,W,3) uint8 colour.
        depth: (H,W) float depth, metres, 0 = invalid.
        K: (3,3) full-image intrinsics, pixels.
        object_mask: (H,W) bool given object mask (None = no object information: an empty observation).
        hand_mask: (H,W) bool given hand mask, or None.
        hand_points: (V,3) vertices of the frame's depth-corrected hand mesh, camera frame, metres, or None.
            Where the object is mostly hidden in a grasp, most of a ragged object mask can be hand pixels bled
            into it, which a 2-D band around an equally ragged hand mask does not catch; in 3-D they lie on the
            hand's surface (on the synthetic hard sets a 6 mm margin takes 80% of a held ball's off-surface
            points and 1% of its own). They are dropped from the valid points; the mask stays as given (giving
            them to the hand shrank a held ball's visible area below the re-localisation's minimum and left
            it untracked for 40 frames).
    """
    H, W = depth.shape
    K = np.asarray(K, float)
    if object_mask is None or not object_mask.any():
        return empty_observation(index, (W, H), K)
    hand = np.zeros((H, W), bool) if hand_mask is None else hand_mask
    hand_band = cv2.dilate(hand.astype(np.uint8), _disk(cfg.hand_dilate_px)).astype(bool) if hand.any() else hand
    on_hand = None
    if hand_points is not None and len(hand_points) and cfg.hand_surface_mm > 0:
        on_hand = _on_hand(depth, K, object_mask, hand_points, 1e-3 * cfg.hand_surface_mm)
    obs = _cut(index, rgb, depth, K, object_mask & ~hand_band, hand, cfg.erode_px, cfg, on_hand)
    if obs.valid.sum() < cfg.sliver_points and hand.any():
        # The band and the erosion guard against a ragged hand border and mixed depth pixels; on slivers between
        # fingers they leave nothing. The loose cut keeps them: its few stray hand pixels are what the robust
        # kernels and the inlier check are for, and a frame without points would be lost for certain.
        loose = _cut(index, rgb, depth, K, object_mask & ~hand, hand, 0, cfg, on_hand)
        if loose.valid.sum() > obs.valid.sum():
            obs = loose
    if not obs.empty:
        obs.scene = scene_view(depth, K, object_mask | hand, cfg.scene_stride, cfg.scene_margin_px)
    return obs


def _on_hand(depth: np.ndarray, K: np.ndarray, mask: np.ndarray, hand_points: np.ndarray, radius: float
             ) -> np.ndarray:
    """(H,W) bool: the pixels of `mask` with valid depth whose back-projected point lies within `radius` metres
    of one of the (V,3) camera-frame `hand_points` (mesh vertices a few mm apart: their nearest one stands in for
    the surface)."""
    pts, pixels = backproject(depth, K, mask)
    out = np.zeros(mask.shape, bool)
    if len(pts) == 0:
        return out
    hand_points = np.asarray(hand_points, float)
    lo, hi = hand_points.min(axis=0) - radius, hand_points.max(axis=0) + radius
    near = np.flatnonzero(((pts >= lo) & (pts <= hi)).all(axis=1))  # the tree is asked only inside the hand's box
    if near.size:
        dist, _ = cKDTree(hand_points).query(pts[near], distance_upper_bound=radius)
        hit = near[np.isfinite(dist)]
        out[pixels[hit, 0], pixels[hit, 1]] = True
    return out


def _cut(index: int, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, obj: np.ndarray, hand: np.ndarray,
         erode_px: int, cfg: ObservationConfig, on_hand: np.ndarray | None = None) -> ObjectObservation:
    """The observation of the (H,W) bool object pixels `obj` (hand removed), eroded by erode_px; the (H,W) bool
    `on_hand` pixels (points on the hand's surface) are never valid points, though they stay in the mask."""
    H, W = depth.shape
    rows, cols = np.nonzero(obj)
    if rows.size == 0:
        return empty_observation(index, (W, H), K)
    r0, r1 = max(rows.min() - cfg.margin_px, 0), min(rows.max() + cfg.margin_px + 1, H)
    c0, c1 = max(cols.min() - cfg.margin_px, 0), min(cols.max() + cfg.margin_px + 1, W)
    crop = (slice(r0, r1), slice(c0, c1))
    Kc = K.copy()
    Kc[0, 2] -= c0
    Kc[1, 2] -= r0
    d = np.ascontiguousarray(depth[crop], dtype=np.float32)
    o = obj[crop]
    h = hand[crop]
    points, normals, normal_ok = depth_to_points_and_normals(d, Kc)
    core = cv2.erode(o.astype(np.uint8), _disk(erode_px)).astype(bool) if erode_px > 0 else o
    depth_ok = d > 0
    valid = core & depth_ok & normal_ok
    bled = np.zeros_like(o) if on_hand is None else o & on_hand[crop]
    valid &= ~bled
    if valid.any():
        # Hand or background pixels bleeding into a ragged mask sit at other depths than the object body.
        median = np.median(d[valid])
        valid &= np.abs(d - median) < cfg.max_depth_jump
    area = int(o.sum())
    depth_ratio = float((o & depth_ok).sum() / max(area, 1))
    touching = h & cv2.dilate(o.astype(np.uint8), _disk(cfg.margin_px // 2)).astype(bool)
    hand_occlusion = float(touching.sum() / max(area + touching.sum(), 1))
    flat = np.flatnonzero(valid.ravel())
    flat = flat[even_stride(flat.size, cfg.sample_points)]  # spatially uniform over the valid pixels
    gray = cv2.cvtColor(np.ascontiguousarray(rgb[crop]), cv2.COLOR_RGB2GRAY)
    return ObjectObservation(index, (int(r0), int(c0)), Kc, (W, H), gray, d, points.astype(np.float32),
                             normals.astype(np.float32), o, h, valid, flat, area, depth_ratio, hand_occlusion,
                             bled=bled)


def canonical_pose(obs: ObjectObservation) -> np.ndarray:
    """(4,4) object(canonical)-to-camera pose that defines the canonical object frame at its first reliable
    observation: origin at the visible points' centroid, axes parallel to that frame's camera axes."""
    T = np.eye(4)
    T[:3, 3] = obs.centroid()
    return T
