"""Asset-free object tracking: coarse RANSAC pose -> keyframe memory pool -> local pose graph (the paper's method),
plus the two baselines it is measured against, all behind one `track(obs) -> FrameResult` interface.

    tracker = make_tracker(TrackerConfig(...))
    for obs in observations:
        result = tracker.track(obs)
    results = gaps.fill_gaps(results, max_gap)  # offline: hidden stretches filled and flagged as such
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Iterator, NamedTuple, Protocol

import numpy as np

from egoaero.geometry import se3
from egoaero.object.coarse import CoarseConfig, CoarseEstimate, FeatureMatcher, FrameFeatures, ransac_pose
from egoaero.object.gaps import GapConfig
from egoaero.object.hand_prior import HandMotionPrior, HandPriorConfig
from egoaero.object.icp import IcpConfig, IcpTracker
from egoaero.object.icp_open3d import Open3dIcpTracker
from egoaero.object.memory_pool import Keyframe, MemoryPool, MemoryPoolConfig, view_direction
from egoaero.object.motion import HeadMotion, pose_jump
from egoaero.object.observation import ObjectObservation, ObservationConfig, canonical_pose, even_stride
from egoaero.object import relocalize
from egoaero.object.pose_graph import FeatureEdge, GraphNode, GraphSolution, PoseGraph, PoseGraphConfig
from egoaero.object.result import FrameResult, TrackStatus
from egoaero.object.tsdf import TSDFVolume

# "gt" is no tracker: the oracle object poses of gt/ (the paper's "with object CAD" row, egoaero.pipeline.track_object)
METHODS = ("memory_pool", "frame_to_frame", "icp", "icp_open3d", "gt")


@dataclass(frozen=True)
class FieldConfig:
    """The online TSDF object field Ω (conf/tracker/default.yaml `object_field`)."""

    voxel_size: float = 0.004
    truncation: float = 0.012
    extent_factor: float = 2.5     # cube side = this x the first observation's diameter ...
    min_extent: float = 0.12       # ... clipped to [min_extent, max_extent], metres
    max_extent: float = 0.45
    max_dims: int = 112
    mask_model_points: int = 300   # surface points E_mask projects


@dataclass(frozen=True)
class GateConfig:
    """What a frame must satisfy to count as tracked (conf/tracker/default.yaml `gates`)."""

    min_points: int = 60           # valid object points below this: LOST (nothing to track)
    init_min_area: int = 800       # pixels; the canonical frame waits for a reliable first observation
    init_min_depth_ratio: float = 0.6
    jump_deg: float = 30.0         # BundleTrack: a pose more than 30 deg / 2 cm from its prediction is rejected
    jump_mm: float = 20.0
    min_inlier_ratio: float = 0.7  # fraction of the frame's points on the model surface at the solution
    min_field_known: float = 0.25  # judge inliers by the field when it knows this share of the points ...
    min_field_known_points: int = 40  # ... or this many of them (a thin object's new view: a quarter is few)
    max_residual_mm: float = 6.0
    reloc_min_inliers: int = 12    # feature inliers a re-localisation needs (no motion prior to check against)
    reloc_min_inlier_ratio: float = 0.85  # ... and the share of its points on the model (min_inlier_ratio is for
                                   # tracking, where the jump gate also checks the pose): a wrong re-acquisition
                                   # would be trusted by every frame after it
    reloc_min_surface: float = 0.15  # a re-localisation needs this share of the memory frames' median visible
                                   # surface (m², not pixels): a sliver at an occluder's edge fits many wrong poses
    reloc_max_seen_through: float = 0.2  # a re-localisation whose model covers more than this share of its
                                   # in-image surface points with pixels that show the scene behind them (the
                                   # observation's SceneView) is not the object's pose: the camera saw through it
    seen_through_mm: float = 10.0  # ... "behind": farther than the model point less this
    reloc_after_frames: int = 3    # frames without a pose after which the motion prior is dropped
    reloc_turns_deg: tuple[float, ...] = (45.0, 90.0, 135.0, 180.0)  # turns tried about each camera axis when
                                   # re-localising with neither features nor hand
    reloc_hypotheses: int = 2      # ... of which the best (by the field) are optimised
    rest_mm: float = 3.0           # the tracked origin moved less than this in the world over the carry test's
                                   # window, and no carry: the object rests (pose_graph.featureless_rotation_prior)
    still_deg: float = 1.0         # a prediction this close to the last pose is "not moving"
    still_mm: float = 2.0
    recheck_deg: float = 5.0       # a feature consensus this far from the motion prediction (within the jump
    recheck_mm: float = 5.0        # gate) is checked against a start from the prediction: stray matches on a
                                   # weakly textured surface agree on a wrong turn now and then
    insert_min_inliers: float = 0.9  # a frame joins the memory pool only with at least this inlier ratio ...
    insert_min_surface: float = 0.15  # ... this share of the memory frames' median visible surface (m²) ...
    insert_min_feature_inliers: int = 8  # ... and this many feature matches to memory frames that agree with it
    insert_overlap_deg: float = 45.0  # ... counted over the keyframes whose view is within this of the frame's;
                                   # with none, over the previous frame's matches ...
    insert_min_chain: int = 3      # ... once this many frames in a row were tracked since a re-localisation
    tie_inliers: float = 0.03      # starts whose solutions fit this equally well ...
    tie_residual: float = 1.25     # ... and whose E_geo RMS is within this factor: the one nearest the prior wins
    reacquire_shift_mm: float = 15.0  # back from a loss on the palm's prediction alone: also start the pose graph
                                   # this far from it along each camera axis (the estimator's error, 1-3 cm, is
                                   # wider than the dense terms' basin) ...
    reloc_search_mm: float = 60.0  # ... and from it moved to where the field fits the frame best, searched this
    reloc_search_steps_mm: tuple[float, ...] = (15.0, 5.0, 2.0)  # far, coarse to fine (relocalize.placed),
    reloc_search_points: int = 150  # with this many of the frame's points


@dataclass(frozen=True)
class TrackerConfig:
    method: str = "memory_pool"
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    coarse: CoarseConfig = field(default_factory=CoarseConfig)
    memory_pool: MemoryPoolConfig = field(default_factory=MemoryPoolConfig)
    pose_graph: PoseGraphConfig = field(default_factory=PoseGraphConfig)
    object_field: FieldConfig = field(default_factory=FieldConfig)
    gates: GateConfig = field(default_factory=GateConfig)
    icp: IcpConfig = field(default_factory=IcpConfig)
    hand_prior: HandPriorConfig = field(default_factory=HandPriorConfig)
    memory_neighbours: int = 2     # E_geo between each memory frame and its nearest-view memory frames (0: none)
    ego_motion: bool = True        # the motion prior in the world frame of stage ego_motion's camera poses
    fill_gaps: bool = True         # offline: poses for hidden stretches (egoaero.object.gaps), status INTERPOLATED
    max_gap: int = 30              # frames: the longest gap plain interpolation fills
    gaps: GapConfig = field(default_factory=GapConfig)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"tracker.method must be one of {', '.join(METHODS)}, got {self.method!r}")


class Tracker(Protocol):
    def track(self, obs: ObjectObservation) -> FrameResult: ...


def _shifted(pose: np.ndarray, mm: float) -> list[np.ndarray]:
    """The (4,4) pose translated by ±mm along each camera axis (6 poses)."""
    return [se3.make_pose(pose[:3, :3], pose[:3, 3] + d) for d in 1e-3 * mm * np.vstack([np.eye(3), -np.eye(3)])]


class _MotionModel:
    """Constant-velocity prediction of the object's pose in the world frame, used only across consecutive tracked
    frames (after a gap the velocity is unknown): W_pred = (W_{t-1} W_{t-2}^-1) W_{t-1} with W = C T, C the
    camera-to-world pose of stage ego_motion and T the object-to-camera pose.

    Predicting in the world frame compensates the head's motion: an object nobody moves stays where it is in the
    world, not in the moving camera. That is the prior for what the object's own observations cannot pin down (a
    textureless ball's spin, a tube sliding along itself). Without camera poses C is the identity (a still head).
    """

    def __init__(self, camera_poses: np.ndarray | None = None) -> None:
        self.head = HeadMotion(camera_poses)
        self.last: tuple[int, np.ndarray] | None = None  # (frame, object-to-camera pose)
        self.velocity: np.ndarray | None = None           # (4,4) world-frame motion per frame

    def still(self, frame: int) -> np.ndarray | None:
        """The last observed pose seen from the camera at `frame` (the object has not moved in the world)."""
        return None if self.last is None else self.head.moved(self.last[1], self.last[0], frame)

    def predict(self, frame: int) -> np.ndarray | None:
        still = self.still(frame)
        if still is None or self.velocity is None or self.last is None or frame != self.last[0] + 1:
            return still
        C = self.head.camera(frame)
        return se3.inverse(C) @ self.velocity @ C @ still

    def update(self, frame: int, pose: np.ndarray) -> None:
        if self.last is not None and frame == self.last[0] + 1:
            self.velocity = (self.head.camera(frame) @ pose
                             @ se3.inverse(self.head.camera(self.last[0]) @ self.last[1]))
        else:
            self.velocity = None
        self.last = (frame, pose)


class _Previous(NamedTuple):
    """The last tracked frame: its observation, (4,4) object-to-camera pose and features (kept, not re-extracted,
    for the next frame's matches), and how many frames in a row were tracked up to it since a re-localisation."""

    obs: ObjectObservation
    pose: np.ndarray
    features: FrameFeatures
    chain: int


@dataclass
class _Candidate:
    """One start's pose-graph solution for the current frame."""

    memory: list[Keyframe]
    solution: GraphSolution
    residual: float      # mm
    inliers: float       # share of the frame's points on the model
    agreeing: int        # feature matches to memory frames that land on their keyframe's point at this pose
    motion: float        # deg + mm from the prior (palm-carried or last pose)
    palm: bool | None = None  # its rotation within the jump gate of the palm's prediction (None: no carry)

    def beats(self, other: _Candidate, tie: float, tie_residual: float) -> bool:
        if abs(self.inliers - other.inliers) > tie:
            return self.inliers > other.inliers
        if self.palm is not None and other.palm is not None and self.palm != other.palm:
            # Equal fits, one where the carrying palm turned the object: its residual is no evidence against it.
            # E_geo's RMS counts only points a memory frame associates: after a hidden turn the true, half-new
            # view has fewer and looser ones than the unturned view of a symmetric body the pool knows well.
            return self.palm
        if max(self.residual, other.residual) > tie_residual * min(self.residual, other.residual):
            return self.residual < other.residual
        if self.agreeing != other.agreeing:
            return self.agreeing > other.agreeing
        return self.motion < other.motion

    def clearly_beats(self, other: _Candidate, tie: float) -> bool:
        """More of the frame on the model by more than `tie`, at no higher E_geo RMS."""
        return self.inliers > other.inliers + tie and self.residual <= other.residual


class FrameToFrameTracker:
    """Baseline: the coarse RANSAC pose from matches to the previous tracked frame only, nothing else."""

    def __init__(self, cfg: TrackerConfig) -> None:
        self.cfg = cfg
        self.matcher = FeatureMatcher(cfg.coarse)
        self.rng = np.random.default_rng(cfg.coarse.seed)
        self.prev: tuple[ObjectObservation, np.ndarray] | None = None

    def track(self, obs: ObjectObservation) -> FrameResult:
        gates = self.cfg.gates
        if obs.empty or obs.valid.sum() < gates.min_points:
            return FrameResult(None, TrackStatus.LOST, reason="no_object")
        feats = self.matcher.extract(obs)
        if self.prev is None:
            pose = canonical_pose(obs)
            self.prev = (obs, pose)
            return FrameResult(pose, TrackStatus.INITIALIZED, confidence=1.0)
        prev_obs, prev_pose = self.prev
        est = _ransac_against(self.matcher, feats, [(self.matcher.extract(prev_obs), prev_pose)], self.cfg.coarse,
                              self.rng)[0]
        if est.pose is None:
            return FrameResult(None, TrackStatus.REJECTED, matches=est.matches, reason="no_consensus")
        self.prev = (obs, est.pose)
        return FrameResult(est.pose, TrackStatus.TRACKED, inlier_ratio=est.inliers / max(est.matches, 1),
                           confidence=est.inliers / max(est.matches, 1), matches=est.matches)


def _ransac_against(matcher: FeatureMatcher, feats: FrameFeatures, references: list[tuple[FrameFeatures, np.ndarray]],
                    cfg: CoarseConfig, rng: np.random.Generator
                    ) -> tuple[CoarseEstimate, list[np.ndarray]]:
    """RANSAC for the current pose from matches to reference frames with known object-to-camera poses.

    Returns the estimate and, per reference, the (P,2) match index pairs (current, reference)."""
    cams, cam_n, objs, obj_n, groups, pairs = [], [], [], [], [], []
    for r, (ref, pose) in enumerate(references):
        idx = matcher.match(feats, ref)
        pairs.append(idx)
        if len(idx) == 0:
            continue
        groups.append(np.full(len(idx), r))
        x, n = ref.in_object_frame(pose)
        cams.append(feats.points[idx[:, 0]])
        cam_n.append(feats.normals[idx[:, 0]])
        objs.append(x[idx[:, 1]])
        obj_n.append(n[idx[:, 1]])
    if not cams:
        return CoarseEstimate(None, 0, 0), pairs
    est = ransac_pose(np.concatenate(cams), np.concatenate(cam_n), np.concatenate(objs), np.concatenate(obj_n),
                      cfg, rng, np.concatenate(groups))
    return est, pairs


class MemoryPoolTracker:
    """The paper's tracker: coarse RANSAC pose, keyframe memory pool, local pose graph with the TSDF field.

    With a hand track (`hand`), a grasped object hidden or turned to unseen views is re-acquired from the palm's
    motion as well as from the pool; with the table's normal, also from turns on the table."""

    def __init__(self, cfg: TrackerConfig, hand: HandMotionPrior | None = None,
                 camera_poses: np.ndarray | None = None, table_normal: np.ndarray | None = None) -> None:
        self.cfg = cfg
        # (3,) unit normal of the table in the world frame of `camera_poses` (stage ego_motion's plane): a pushed
        # or put-down object turns about it, which no camera axis of a downward-looking head is
        self.table_normal = None if table_normal is None else np.asarray(table_normal, float)
        self.hand = hand
        self.history: list[tuple[int, np.ndarray]] = []  # recent observed (frame, pose), bounded
        self.seen: list[tuple[int, np.ndarray]] = []  # ... and (frame, pose at the visible object's centroid)
        self.carry_ref: tuple[int, np.ndarray] | None = None  # (frame, pose) where the hand started carrying
        self._carry_tested = -1      # last tracked frame the carry test has seen
        self._carry_failures = 0     # consecutive failed carry tests while carrying
        self.matcher = FeatureMatcher(cfg.coarse)
        self.rng = np.random.default_rng(cfg.coarse.seed)
        self.pool = MemoryPool(cfg.memory_pool)
        self.graph = PoseGraph(cfg.pose_graph)
        self.field: TSDFVolume | None = None
        self.model_points: np.ndarray | None = None
        self.motion = _MotionModel(camera_poses)
        self.prev: _Previous | None = None  # the last tracked frame
        self.timing: dict[str, float] = {}  # wall seconds per part of the method, summed over frames

    @contextmanager
    def _timed(self, part: str) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        self.timing[part] = self.timing.get(part, 0.0) + time.perf_counter() - t0

    # -- the algorithm -----------------------------------------------------------------------------------------

    def track(self, obs: ObjectObservation) -> FrameResult:
        gates = self.cfg.gates
        if obs.empty or obs.valid.sum() < gates.min_points:
            return FrameResult(None, TrackStatus.LOST, reason="no_object")
        if self.field is None:
            return self._initialize(obs)
        assert self.motion.last is not None
        gap = obs.index - self.motion.last[0]  # frames since the last observed pose
        # After more than a short loss the object may be anywhere: match against the whole pool, trust no prior.
        relocalizing = gap > gates.reloc_after_frames
        if relocalizing and obs.surface_area < gates.reloc_min_surface * self.pool.median_surface_area():
            return FrameResult(None, TrackStatus.REJECTED, reason="little_visible")
        with self._timed("features"):
            feats = self.matcher.extract(obs)
        last = self.motion.still(obs.index)
        assert last is not None
        predicted = self.motion.predict(obs.index)
        with self._timed("coarse"):
            coarse, references = self._coarse(obs, feats, None if relocalizing else predicted, relocalizing)
        carried = self._hand_prediction(obs.index)
        recentered: list[np.ndarray] = []
        if relocalizing and coarse.inliers < gates.reloc_min_inliers:
            coarse = CoarseEstimate(None, coarse.inliers, coarse.matches)
            # Last resort without features: the last pose moved to where the object is seen now and turned by the
            # hypotheses the field recognises best. Only a view the field knows passes the checks (a symmetric
            # object, or one turned by about a tried angle while hidden). Tried beside the palm's prediction too:
            # a hand that let go while the object was lost still "carries" it.
            base = self._recentered(obs)
            # Also placed where the field fits: the unturned pose (the last pose may have been off, a smooth surface
            # sliding along itself before the loss, and the centroid's shift keeps that offset) and, without a
            # carry, where the palm would have carried it (a hand may have picked the object up while it hid it).
            # Judged by the re-localisation checks.
            grasped = self._grasped(obs.index) if carried is None else None
            recentered = self._turned_hypotheses(obs, base) + self._placed(
                obs, [T for T in (base, grasped) if T is not None])
            if grasped is not None:
                # As it is, too: where the field knows little of the view the object was turned to, the search
                # can slide a right palm prediction onto a wrong surface.
                recentered.append(grasped)
        if relocalizing and coarse.pose is None and carried is None and not recentered:
            return FrameResult(None, TrackStatus.REJECTED, matches=coarse.matches, reason="no_relocalization")
        if carried is not None and (gap > 1 or coarse.pose is None):
            predicted = carried  # the palm knows better than constant velocity where a carried object went
        starts = [coarse.pose] if coarse.pose is not None else []
        starts += recentered
        if carried is not None and (coarse.pose is None or not self._within_jump(coarse.pose, carried, 1)):
            starts.append(carried)
            if gap > 1 and coarse.pose is None:
                starts += _shifted(carried, gates.reacquire_shift_mm) + self._placed(obs, [carried])
            if coarse.pose is None and not relocalizing:
                starts.append(last)  # the hand may be letting go: the object stays where it was
        elif carried is None and not relocalizing and (
                coarse.pose is None or not self._within_jump(coarse.pose, predicted, gap)):
            # No feature consensus, or one far from the motion prediction (repeated texture, a symmetric view):
            # the dense terms decide, from the last pose (what they cannot observe, e.g. a ball's spin, then
            # stays put instead of drifting with an extrapolated velocity) and from the prediction when it moves.
            starts.append(last)
            deg, mm = pose_jump(predicted, last)
            if deg > gates.still_deg or mm > gates.still_mm:
                starts.append(predicted)
        elif coarse.pose is not None and not relocalizing and predicted is not None and predicted is not carried:
            deg, mm = pose_jump(coarse.pose, predicted)
            if deg > gates.recheck_deg or mm > gates.recheck_mm:
                starts.append(predicted)
        # Judged once per frame: the carry state is settled above and the history does not change per start.
        firm = self.cfg.pose_graph.featureless_rotation_prior if coarse.pose is None and self._at_rest() else 1.0
        best, jumped, reason = None, None, ""
        for initial in starts:
            with self._timed("select"):
                memory = self.pool.select(obs, initial)
            with self._timed("pose_graph"):
                solution = self._optimize(obs, feats, initial, memory, references, coarse.pose, firm)
            pose = solution.poses[0]
            residual, inliers = solution.geo_rms_mm, self._inlier_ratio(solution, obs.sample.size)
            # The re-localisation checks (the seen-through share among them, projected only where it is judged).
            strict = relocalizing and not (carried is not None and initial is carried)
            reason = self._check(pose, predicted, residual, inliers, gap, strict,
                                 self._seen_through(obs, pose) if strict else 0.0)
            if reason and reason != "pose_jump":
                continue
            # Equally good fits: the one more feature matches agree with wins (evidence beats a prior; judged at
            # each fit, not by where it started: a weak consensus of a few matches on a smooth surface is often
            # 10-20 deg off, and refining it does not always recover), then the one nearest the prior: where the palm put the object, else the last rotation at the predicted
            # position. An extrapolated rotation would turn an unobservable spin into steady drift; a lifted
            # object's linear velocity is real, and the last position would make a symmetric one lag behind.
            ahead = last if predicted is None else predicted
            prior = carried if carried is not None else se3.make_pose(last[:3, :3], ahead[:3, 3])
            turn, shift = pose_jump(pose, prior)  # the prior is the palm's prediction whenever there is one
            candidate = _Candidate(memory, solution, residual, inliers, self._agreement(feats, pose, references)[0],
                                   turn + shift, None if carried is None else turn <= gates.jump_deg)
            if reason:
                if jumped is None or candidate.beats(jumped, gates.tie_inliers, gates.tie_residual):
                    jumped = candidate
            elif best is None or candidate.beats(best, gates.tie_inliers, gates.tie_residual):
                best = candidate
        if (best is not None and jumped is not None and jumped.clearly_beats(best, gates.tie_inliers)
                and self._within_jump(jumped.solution.poses[0], predicted, gap, turn_only=True)):
            # The prediction is extrapolated from the track's own last poses: where those lagged behind a moving
            # object (a smooth surface sliding along itself), a start within the gate fits the frame worse than
            # the consensus beyond it. A shift is rejected only where the frame does not contradict the prediction;
            # a turn beyond the gate always is (a symmetric object fits its wrong turns equally well).
            best = jumped
        if best is None:
            return FrameResult(None, TrackStatus.REJECTED, residual, inliers, matches=coarse.matches, reason=reason)
        memory, solution, residual, inliers = best.memory, best.solution, best.residual, best.inliers
        pose = solution.poses[0]
        for kf, refined in zip(memory, solution.poses[1:]):
            if not kf.fixed:
                kf.pose = refined  # memory frames' refined poses are written back
        with self._timed("memory_update"):
            # A wrong pose written into the pool would be trusted by every later frame: only frames tracked from
            # a motion prior (not just re-localised) may become memory, and `_joins_pool` says which. The dense
            # fit alone cannot tell a symmetric object's spin or a face sliding along itself, so the features must
            # agree too: with the keyframes that share the view, the previous frame's only where none does (the
            # chain could carry its drift, but without it the pool could not grow into new views).
            if not relocalizing and self._joins_pool(obs, feats, pose, references, inliers):
                self._remember(obs, feats, pose)
        status = TrackStatus.RELOCALIZED if relocalizing else TrackStatus.TRACKED
        self._observed(obs.index, pose, obs.centroid())
        assert self.prev is not None
        self.prev = _Previous(obs, pose, feats, 0 if relocalizing else self.prev.chain + 1)
        return FrameResult(pose, status, residual, inliers, confidence=self._confidence(residual, inliers),
                           matches=coarse.matches)

    def _initialize(self, obs: ObjectObservation) -> FrameResult:
        """Define the canonical frame at the first reliable observation and start the pool and field there."""
        gates, fcfg = self.cfg.gates, self.cfg.object_field
        if obs.area < gates.init_min_area or obs.depth_ratio < gates.init_min_depth_ratio:
            return FrameResult(None, TrackStatus.LOST, reason="not_initialized")
        pose = canonical_pose(obs)
        pts = obs.points[obs.valid].astype(float) - pose[:3, 3]
        diameter = 2.0 * float(np.percentile(np.linalg.norm(pts, axis=1), 98))
        extent = float(np.clip(fcfg.extent_factor * diameter, fcfg.min_extent, fcfg.max_extent))
        # The visible surface is the object's front: centre the volume half a diameter behind it, along the
        # viewing ray (canonical axes are this frame's camera axes).
        center = 0.5 * diameter * pose[:3, 3] / np.linalg.norm(pose[:3, 3])
        self.field = TSDFVolume.around(center, extent, fcfg.voxel_size, fcfg.truncation, max_dims=fcfg.max_dims)
        feats = self.matcher.extract(obs)
        self._remember(obs, feats, pose, force=True)
        self._observed(obs.index, pose, obs.centroid())
        self.prev = _Previous(obs, pose, feats, 0)
        return FrameResult(pose, TrackStatus.INITIALIZED, 0.0, 1.0, confidence=1.0, matches=len(feats))

    def _coarse(self, obs: ObjectObservation, feats: FrameFeatures, predicted: np.ndarray | None,
                relocalizing: bool) -> tuple[CoarseEstimate, list[tuple[Keyframe | None, np.ndarray]]]:
        """T̃_t from matches to the previous frame and to memory keyframes (all of them when re-localising)."""
        if relocalizing or predicted is None:
            candidates = list(self.pool.keyframes)
        else:
            candidates = self.pool.select(obs, predicted)
        refs: list[tuple[FrameFeatures, np.ndarray]] = [(k.features, k.pose) for k in candidates]
        owners: list[Keyframe | None] = list(candidates)
        if self.prev is not None and not relocalizing:
            refs.append((self.prev.features, self.prev.pose))
            owners.append(None)
        est, pairs = _ransac_against(self.matcher, feats, refs, self.cfg.coarse, self.rng)
        return est, list(zip(owners, pairs))

    def _optimize(self, obs: ObjectObservation, feats: FrameFeatures, initial: np.ndarray, memory: list[Keyframe],
                  references: list[tuple[Keyframe | None, np.ndarray]], coarse_pose: np.ndarray | None,
                  rotation_prior: float = 1.0) -> GraphSolution:
        """The local pose graph over {t} ∪ K_t. E_feat edges of the current frame are RANSAC's inliers only (none
        without a consensus): on a featureless or symmetric surface stray matches would otherwise turn the
        object along its unobservable directions. rotation_prior: the current node's GraphNode.rotation_prior."""
        nodes = [GraphNode(obs, initial, rotation_prior=rotation_prior)] + [
            GraphNode(k.obs, k.pose, fixed=k.fixed) for k in memory]
        index = {k.frame: n for n, k in enumerate(memory, start=1)}
        edges: list[FeatureEdge] = []
        for owner, idx in references:
            if coarse_pose is None or owner is None or owner.frame not in index or len(idx) == 0:
                continue
            ok = self._agreeing(feats, coarse_pose, owner, idx)
            if ok.any():
                edges.append(FeatureEdge(0, index[owner.frame], feats.points[idx[ok, 0]],
                                         owner.features.points[idx[ok, 1]]))
        for (a, b), (pa, pb) in self.pool.pair_matches.items():
            if a in index and b in index:
                edges.append(FeatureEdge(index[a], index[b], pa, pb))
        n = len(nodes)
        geo_pairs = [(0, k) for k in range(1, n)] + [(k, 0) for k in range(1, n)]
        if self.cfg.memory_neighbours > 0 and n > 2:
            views = np.stack([view_direction(node.pose) for node in nodes[1:]])
            angle = np.arccos(np.clip(views @ views.T, -1.0, 1.0))
            np.fill_diagonal(angle, np.inf)
            near = np.argsort(angle, axis=1)[:, : self.cfg.memory_neighbours]
            links = {tuple(sorted((a + 1, int(b) + 1))) for a in range(n - 1) for b in near[a]}
            geo_pairs += [(a, b) for a, b in sorted(links)] + [(b, a) for a, b in sorted(links)]
        return self.graph.optimize(nodes, edges, geo_pairs, self.field, self.model_points)

    def _agreeing(self, feats: FrameFeatures, pose: np.ndarray, reference: Keyframe | _Previous,
                  idx: np.ndarray) -> np.ndarray:
        """(P,) bool: which matches `idx` (current, reference) map, at the current frame's (4,4) object-to-camera
        `pose`, to within the RANSAC inlier distance of the reference frame's canonical point."""
        x_cur = se3.transform_points(se3.inverse(pose), feats.points[idx[:, 0]])
        x_ref, _ = reference.features.in_object_frame(reference.pose)
        return np.linalg.norm(x_cur - x_ref[idx[:, 1]], axis=1) < self.cfg.coarse.inlier_mm * 1e-3

    def _agreement(self, feats: FrameFeatures, pose: np.ndarray,
                   references: list[tuple[Keyframe | None, np.ndarray]]) -> tuple[int, int]:
        """How many of the frame's feature matches to memory keyframes (not to the previous frame) land, at the
        (4,4) object-to-camera `pose`, within the RANSAC inlier distance of the keyframes' canonical points; and
        how many there are."""
        agree = total = 0
        for owner, idx in references:
            if owner is None or len(idx) == 0:
                continue
            agree += int(self._agreeing(feats, pose, owner, idx).sum())
            total += len(idx)
        return agree, total

    def _joins_pool(self, obs: ObjectObservation, feats: FrameFeatures, pose: np.ndarray,
                    references: list[tuple[Keyframe | None, np.ndarray]], inliers: float) -> bool:
        """A tracked frame may become memory (`_remember` still asks for quality and a new view): a clear dense
        fit, at least insert_min_surface of the memory frames' median visible surface (a sliver at an occluder's
        edge fits many wrong poses as tightly as the right one, and shows too little to match features on, so
        the consistency check passes it on nothing), and feature matches that agree with the pose."""
        gates = self.cfg.gates
        return (inliers >= gates.insert_min_inliers
                and obs.surface_area >= gates.insert_min_surface * self.pool.median_surface_area()
                and self._memory_agrees(feats, pose, references))

    def _memory_agrees(self, feats: FrameFeatures, pose: np.ndarray,
                       references: list[tuple[Keyframe | None, np.ndarray]]) -> bool:
        """The keyframe consistency check (`_agreement`) over the keyframes that share the frame's view (within
        insert_overlap_deg at this (4,4) object-to-camera `pose`): insert_min_feature_inliers agreeing matches,
        or half of them when there are fewer (a textureless object has no features to agree or disagree).

        A frame that shows a side no keyframe saw has only stray matches to them, which agree with no pose: it
        is checked against the previous tracked frame's matches instead, the chain it was tracked along, once
        that chain is insert_min_chain frames long: otherwise the pool could never grow past its first views once
        the object turned away from them, and the track would drift on frame-to-frame evidence alone. A wrong
        re-localisation (a symmetric body upside down) also shows a side no keyframe saw; the jump gate drops it
        within a few frames, before its chain is long enough to write it into the pool."""
        gates = self.cfg.gates
        view = view_direction(pose)
        shared = [(owner, idx) for owner, idx in references if owner is not None
                  and np.degrees(np.arccos(np.clip(view @ owner.view, -1.0, 1.0))) <= gates.insert_overlap_deg]
        if shared:
            agree, total = self._agreement(feats, pose, shared)
        else:
            chained = [idx for owner, idx in references if owner is None]
            if self.prev is None or not chained or self.prev.chain < gates.insert_min_chain:
                return False
            agree, total = int(self._agreeing(feats, pose, self.prev, chained[0]).sum()), len(chained[0])
        return agree >= min(gates.insert_min_feature_inliers, int(np.ceil(0.5 * total)))

    def _observed(self, frame: int, pose: np.ndarray, centroid: np.ndarray | None = None) -> None:
        """Record a tracked frame's (4,4) object-to-camera pose and its visible object's (3,) camera-frame centroid
        (None: the pose's origin)."""
        self.motion.update(frame, pose)
        keep = self.cfg.hand_prior.window + 1
        self.history = (self.history + [(frame, pose)])[-keep:]
        seen = se3.make_pose(np.eye(3), pose[:3, 3] if centroid is None else centroid)
        self.seen = (self.seen + [(frame, seen)])[-keep:]

    def _at_rest(self) -> bool:
        """Is the object resting: not carried, and its tracked origin still in the world (within rest_mm) over
        the recent tracked frames (the carry test's window)? A resting object does not turn by itself; where
        nothing but the dense terms tells its rotation, they are not to turn it either. (Not the visible
        centroid: a ball's visible cap moves by millimetres with the viewpoint.)"""
        if self.carry_ref is not None or len(self.history) < 2:
            return False
        f1, last = self.history[-1]
        head = self.motion.head
        return all(np.linalg.norm(head.moved(T, f, f1)[:3, 3] - last[:3, 3]) * 1e3 <= self.cfg.gates.rest_mm
                   for f, T in self.history[:-1])

    def _recentered(self, obs: ObjectObservation) -> np.ndarray | None:
        """The last pose shifted by how far the visible object's centroid moved since the last tracked frame."""
        if self.prev is None:
            return None
        prev_obs, prev_pose = self.prev.obs, self.prev.pose
        head = self.motion.head.between(prev_obs.index, obs.index)
        pose = head @ prev_pose
        pose[:3, 3] += obs.centroid() - se3.transform_points(head, prev_obs.centroid()[None])[0]
        return pose

    def _turned_hypotheses(self, obs: ObjectObservation, base: np.ndarray | None) -> list[np.ndarray]:
        """Re-localisation hypotheses without features or hand: the (4,4) `base` pose, and the best
        reloc_hypotheses of it turned about the visible centroid by reloc_turns_deg about each camera axis and the
        table's normal (relocalize.turned), ranked by the share of the frame's points the field puts on the
        surface.

        The base (the object did not turn while hidden) is always tried, never ranked away: its translation is
        only the visible centroid's shift, which a different visible part of the object moves by centimetres, so
        before the pose graph has aligned it the field scores it below a wrong turn that happens to fit (any
        turn fits a ball). After the pose graph, equal fits go to the start nearest the prior."""
        if base is None:
            return []
        axes = np.eye(3)
        if self.table_normal is not None:
            axes = np.vstack([axes, self.motion.head.camera(obs.index)[:3, :3].T @ self.table_normal])
        poses = relocalize.turned(base, obs.centroid(), self.cfg.gates.reloc_turns_deg, axes)
        if self.field is None or not self.field.ready or not poses:
            return [base]
        share = relocalize.on_surface(self.field, obs.sampled_points(), poses, self._surface_tol)
        order = np.argsort(-share, kind="stable")[: self.cfg.gates.reloc_hypotheses]
        return [base] + [poses[i] for i in order]

    def _placed(self, obs: ObjectObservation, poses: list[np.ndarray]) -> list[np.ndarray]:
        """The (4,4) `poses` with their translations searched on the field (relocalize.placed), with one subsample
        of the frame's points; empty while the field is not ready."""
        gates = self.cfg.gates
        if self.field is None or not self.field.ready or not poses:
            return []
        pts = obs.sampled_points()
        pts = pts[even_stride(len(pts), gates.reloc_search_points)]
        steps = tuple(1e-3 * s for s in gates.reloc_search_steps_mm)
        return [relocalize.placed(self.field, pts, T, self._surface_tol, 1e-3 * gates.reloc_search_mm, steps)
                for T in poses]

    @property
    def _surface_tol(self) -> float:
        """Metres from the field's zero level set within which a point counts as on the surface (two E_sdf
        scales) when hypotheses are ranked."""
        return 2 * self.cfg.pose_graph.sdf_scale_mm * 1e-3

    def _hand_prediction(self, frame: int) -> np.ndarray | None:
        """Where the palm carried the object to by `frame`, while the recent frames show it moving with the hand.

        Propagated from the frame at which carrying was established (not frame to frame), so the estimator's
        per-frame jitter does not accumulate in what the object's own observations cannot pin down."""
        if self.hand is None or not self.cfg.hand_prior.enabled or not self.history:
            return None
        if self.history[-1][0] != self._carry_tested:  # a new tracked frame: test again (hysteresis on release)
            self._carry_tested = self.history[-1][0]
            # Judged on the tracked origins and on the visible object's centroids: the first lag a lift along a
            # direction the dense terms cannot see (a bottle raised along its axis stays put in its track), the
            # second shift when an occluder covers part of the object; either showing the carry is enough.
            verdicts = [self.hand.carried(track, self.motion.head) for track in (self.history, self.seen)]
            carried = True if True in verdicts else (False if False in verdicts else None)
            if carried:
                self._carry_failures = 0
                if self.carry_ref is None:
                    self.carry_ref = self.history[-1]
            elif carried is not None and self.carry_ref is not None:
                # A palm pausing with the object in it says nothing either way: only a contradiction releases.
                self._carry_failures += 1
                if self._carry_failures >= self.cfg.hand_prior.release_after:
                    self.carry_ref, self._carry_failures = None, 0
        if self.carry_ref is None:
            return None
        ref, pose = self.carry_ref
        return self.hand.propagate(pose, ref, frame)

    def _grasped(self, frame: int) -> np.ndarray | None:
        """The last tracked pose carried by the palm's motion from the latest tracked frame with a hand to
        `frame`: where the object went had the hand grasped it unseen (None without a hand at both)."""
        if self.hand is None or not self.cfg.hand_prior.enabled:
            return None
        for tracked, pose in reversed(self.history):
            if self.hand.has(tracked):
                return self.hand.propagate(pose, tracked, frame)
        return None

    def _inlier_ratio(self, solution: GraphSolution, points: int) -> float:
        """The share of the current frame's `points` (sampled points) that agree with the model: judged by the field
        where it knows enough of the space around them (a new view of unseen surface is neutral, not a failure),
        else by the memory frames' depth."""
        gates = self.cfg.gates
        known = solution.field_known
        if known >= gates.min_field_known or known * points >= gates.min_field_known_points:
            return solution.field_inliers
        return solution.geo_support

    def _within_jump(self, pose: np.ndarray, predicted: np.ndarray | None, gap: int, turn_only: bool = False
                     ) -> bool:
        """The pose-jump gate: at most jump_deg / jump_mm (turn_only: only the turn is judged) from the motion
        prediction per elapsed frame."""
        if predicted is None:
            return True
        deg, mm = pose_jump(pose, predicted)
        return deg <= self.cfg.gates.jump_deg * gap and (turn_only or mm <= self.cfg.gates.jump_mm * gap)

    def _seen_through(self, obs: ObjectObservation, pose: np.ndarray) -> float:
        """SceneView.seen_through of the model's surface points at the (4,4) object-to-camera `pose` (0 without
        a model or a scene view)."""
        if self.model_points is None or obs.scene is None:
            return 0.0
        return obs.scene.seen_through(se3.transform_points(pose, self.model_points),
                                      1e-3 * self.cfg.gates.seen_through_mm)

    def _check(self, pose: np.ndarray, predicted: np.ndarray | None, residual: float, inliers: float, gap: int,
               relocalizing: bool, seen_through: float = 0.0) -> str:
        """Tracking-loss checks (too little of the frame on the model, high residual), for a re-localisation
        the model seen through (`seen_through`, _seen_through's share) and, while tracking, the pose-jump gate: a
        frame failing them is flagged, never guessed. Returns the failed check ("" = passed)."""
        gates = self.cfg.gates
        if inliers < (gates.reloc_min_inlier_ratio if relocalizing else gates.min_inlier_ratio):
            return "low_inliers"
        if not np.isfinite(residual) or residual > gates.max_residual_mm:
            return "high_residual"
        if relocalizing and seen_through > gates.reloc_max_seen_through:
            return "seen_through"
        if not relocalizing and not self._within_jump(pose, predicted, gap):
            return "pose_jump"
        return ""

    def _remember(self, obs: ObjectObservation, feats: FrameFeatures, pose: np.ndarray, force: bool = False) -> None:
        """Memory update: insert the frame when it is good and shows new views; fuse it into the field."""
        quality = self.pool.quality(obs, pose)
        if not (force or self.pool.should_insert(quality, pose)):
            return
        self.pool.insert(Keyframe(obs.index, obs, feats, pose, quality, fixed=force), self.matcher)
        assert self.field is not None
        self.field.integrate(obs.depth, obs.K, pose, obs.object_mask, obs.hand_mask)
        self.model_points, _ = self.field.surface_points(self.cfg.object_field.mask_model_points)

    def _confidence(self, residual: float, inliers: float) -> float:
        return float(np.clip(inliers * (1.0 - residual / self.cfg.gates.max_residual_mm), 0.0, 1.0))


class IcpBaseline:
    """Baseline: point-to-plane ICP frame-to-model behind the same interface: egoaero.object.icp (`icp`) or the
    Open3D reference implementation (`icp_open3d`, optional package; refused at start without it)."""

    def __init__(self, cfg: TrackerConfig) -> None:
        self._icp = Open3dIcpTracker(cfg.icp) if cfg.method == "icp_open3d" else IcpTracker(cfg.icp)

    def track(self, obs: ObjectObservation) -> FrameResult:
        return self._icp.track(obs)


def make_tracker(cfg: TrackerConfig, hand: HandMotionPrior | None = None,
                 camera_poses: np.ndarray | None = None, table_normal: np.ndarray | None = None) -> Tracker:
    """The tracker `tracker.method` names (only the memory-pool method uses a hand track, the (T,4,4)
    camera-to-world poses of stage ego_motion and the (3,) world-frame table normal)."""
    if cfg.method == "gt":
        raise ValueError("tracker.method=gt is the oracle poses of gt/, not a tracker (egoaero.pipeline.track_object)")
    if cfg.method == "memory_pool":
        return MemoryPoolTracker(cfg, hand, camera_poses, table_normal)
    return FrameToFrameTracker(cfg) if cfg.method == "frame_to_frame" else IcpBaseline(cfg)
