"""Online quality assessment by bounded recoverability (the paper's appendix "Details of Online Ego Data Quality
Assessment"): project the demo with bounded, local finger corrections, then measure what the projection could
and could not recover.

    g_t^f (before/after) = mean over the contact points of pad P_f (its vertices nearest the object) of d(v_t, M_O)
    Q_rec^f  = 1/|W| sum_{t in W} 1[g_t^{f,after} < eps_g  and  ||Delta H_t^f|| < eps_Delta]
    B_repair = median_{t in W, f in C} ||Delta H_t^f|| / delta_max
    R_after  = (mean_{t,f in C} ReLU(g_t^{f,after} - eps_g) + mean_t pen_t^after) / residual_scale
    U        = u_track + u_articulation + u_motion      (fractions of frames with unresolved failures)
    Q        = exp(-alpha R_after - beta B_repair - gamma U)

W is the active manipulation window (frames where the object moves, padded); C the candidate fingers (the thumb,
the opposing finger -- argmin over index..little of the median gap in W -- and any finger whose median gap in W
is within candidate_gap). pen_t is the depth of the k-th deepest hand vertex beyond the penetration tolerance.
u_track: frames (all T) with severe object tracking failure; u_articulation: hand frames in W with an implausible
articulation; u_motion: object-motion frames without any recoverable finger contact.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np

from egoaero.contact.gaps import finger_gaps, pad_vertex_sets, vertex_signed_distances
from egoaero.demo.assemble import Demo
from egoaero.geometry.surface import SurfaceSamples
from egoaero.hand.skeleton import FINGERS
from egoaero.quality.articulation import implausible_articulation
from egoaero.quality.config import QualityConfig
from egoaero.quality.projection import Projection, bounded_projection
from egoaero.quality.tracking import TrackEvidence, tracking_failures
from egoaero.quality.window import active_window, object_motion

DECISIONS = ("accept", "repairable", "recapture")
# Failure attribution: each term of -log Q, by name.
TERMS = ("residual_gap", "residual_penetration", "repair_budget", "object_tracking", "hand_articulation",
         "object_motion_without_contact")


class ContactState(IntEnum):
    """Per-frame, per-finger contact state (diagnostics.npz `state`)."""

    OUTSIDE = 0        # the frame is outside the active window
    INVALID = 1        # no hand or no object pose in this frame
    FREE = 2           # not a candidate contact finger
    CONTACT = 3        # in contact as reconstructed (g_before < eps_g), and recoverable
    REPAIRED = 4       # recoverable by the bounded projection (g_after < eps_g, ||Delta|| < eps_Delta)
    UNRECOVERABLE = 5  # a candidate finger the bounded projection cannot bring into contact


def penetration_depths(vertices: np.ndarray, valid: np.ndarray, object_poses: np.ndarray, surface: SurfaceSamples,
                       tolerance: float, k: int) -> np.ndarray:
    """(T,) the k-th largest ReLU(-s - tolerance) over the hand vertices, metres (NaN where not valid)."""
    out = np.full(len(vertices), np.nan)
    for t in np.flatnonzero(valid):
        d, _ = vertex_signed_distances(np.asarray(vertices[t], float), object_poses[t], surface)
        depth = np.maximum(-d - tolerance, 0.0)
        kk = min(k, len(depth))
        out[t] = float(np.partition(depth, len(depth) - kk)[len(depth) - kk]) if kk else 0.0
    return out


@dataclass
class QualityAssessment:
    """Everything the quality stage reports (T frames; gaps in metres; fingers thumb..little)."""

    decision: str
    score: float
    terms: dict[str, float]                 # R_after, r_gap, r_pen, B_repair, U_unresolved, u_*
    contributions: dict[str, float]         # each TERMS entry's share of -log Q
    attribution: list[str]                  # failure attribution: TERMS that matter, largest first
    candidates: np.ndarray                  # (5,) bool
    opposing_finger: int                    # 1..4, or -1 without a window
    q_rec: np.ndarray                       # (5,) Q_rec^f (NaN for non-candidates)
    gaps_before: np.ndarray                 # (T,5)
    gaps_after: np.ndarray                  # (T,5)
    projection: Projection
    recoverable: np.ndarray                 # (T,5) bool, the Q_rec indicator
    state: np.ndarray                       # (T,5) int8 ContactState
    window: np.ndarray                      # (T,) bool W
    moving: np.ndarray                      # (T,) bool, object motion
    track_failure: np.ndarray               # (T,) bool
    track_causes: dict[str, np.ndarray]
    articulation_failure: np.ndarray        # (T,) bool
    articulation_causes: dict[str, np.ndarray]
    motion_without_contact: np.ndarray      # (T,) bool
    penetration_before: np.ndarray          # (T,) metres
    penetration_after: np.ndarray           # (T,) metres
    gaps_reference: np.ndarray | None = None  # (T,5) gaps of another demo (contact_opt's), for the report only
    notes: list[str] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """Per-frame diagnostics for diagnostics.npz."""
        out = {"gaps_before": self.gaps_before, "gaps_after": self.gaps_after,
               "correction": self.projection.correction, "correction_norm": self.projection.norms,
               "recoverable": self.recoverable, "state": self.state.astype(np.int8), "window": self.window,
               "moving": self.moving, "track_failure": self.track_failure,
               "articulation_failure": self.articulation_failure,
               "motion_without_contact": self.motion_without_contact,
               "penetration_before": self.penetration_before, "penetration_after": self.penetration_after,
               "candidates": self.candidates, "q_rec": self.q_rec}
        if self.gaps_reference is not None:
            out["gaps_contact_opt"] = self.gaps_reference
        return out

    def summary(self) -> dict[str, Any]:
        """The JSON report (no NaN: missing numbers are null)."""
        def mm(x: np.ndarray) -> float | None:
            x = x[np.isfinite(x)]
            return round(float(np.median(x)) * 1000, 3) if len(x) else None

        W = self.window
        norms = self.projection.norms
        per_finger = {}
        for f, name in enumerate(FINGERS):
            states = self.state[W, f]
            per_finger[name] = {
                "candidate": bool(self.candidates[f]),
                "q_rec": None if not np.isfinite(self.q_rec[f]) else round(float(self.q_rec[f]), 4),
                "gap_before_mm_median": mm(self.gaps_before[W, f]),
                "gap_after_mm_median": mm(self.gaps_after[W, f]),
                "correction_mm_median": mm(norms[W & self.projection.projected, f]),
                "correction_mm_max": (round(float(norms[W, f].max()) * 1000, 3) if W.any() else None),
                "states": {s.name.lower(): int((states == s).sum()) for s in ContactState if s != ContactState.OUTSIDE},
            }
            if self.gaps_reference is not None:
                per_finger[name]["gap_contact_opt_mm_median"] = mm(self.gaps_reference[W, f])
        frames = np.flatnonzero(W)
        return {
            "decision": self.decision,
            "score": round(float(self.score), 6),
            "terms": {k: round(float(v), 6) for k, v in self.terms.items()},
            "contributions": {k: round(float(v), 6) for k, v in self.contributions.items()},
            "attribution": self.attribution,
            "primary_failure": self.attribution[0] if self.attribution else None,
            "opposing_finger": FINGERS[self.opposing_finger] if self.opposing_finger > 0 else None,
            "per_finger": per_finger,
            "window": {"frames": int(W.sum()), "first": int(frames[0]) if len(frames) else None,
                       "last": int(frames[-1]) if len(frames) else None, "object_motion_frames": int(self.moving.sum())},
            "failures": {
                "object_tracking_frames": int(self.track_failure.sum()),
                "object_tracking_causes": {k: int(v.sum()) for k, v in self.track_causes.items()},
                "articulation_frames": int((self.articulation_failure & W).sum()),
                "articulation_causes": {k: int((v & W).sum()) for k, v in self.articulation_causes.items()},
                "motion_without_contact_frames": int(self.motion_without_contact.sum()),
            },
            "penetration_mm_max_after": (round(float(np.nanmax(self.penetration_after[W])) * 1000, 3)
                                         if np.isfinite(self.penetration_after[W]).any() else None),
            "frames": int(len(W)),
            "notes": self.notes,
        }


def _median_over(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """(5,) median over the given frames of each column, NaN where none is finite."""
    out = np.full(x.shape[1], np.nan)
    for f in range(x.shape[1]):
        v = x[rows, f]
        v = v[np.isfinite(v)]
        if len(v):
            out[f] = np.median(v)
    return out


def decide(score: float, cfg: QualityConfig) -> str:
    if score >= cfg.score.accept_score:
        return "accept"
    if score >= cfg.score.repair_score:
        return "repairable"
    return "recapture"


def assess(demo: Demo, surface: SurfaceSamples, centroid: np.ndarray, evidence: TrackEvidence,
           cfg: QualityConfig, reference_vertices: np.ndarray | None = None) -> QualityAssessment:
    """Assess one demo.

    Args:
        demo: the assembled demo (table frame, metres).
        surface: samples of the object mesh M_O (object frame).
        centroid: (3,) the mesh centroid, object frame, metres (object motion is measured there).
        evidence: the tracker's per-frame status/diagnostics (fields may be None).
        reference_vertices: (T,V,3) optional hand vertices of another demo of the same recording (the
            contact-optimized one), table frame: only their gaps are reported.
    """
    notes: list[str] = []
    rc, sc = cfg.recoverability, cfg.score
    T = len(demo.hand_vertices)
    fps = float(demo.header.get("fps", 30.0) or 30.0)
    hand_valid = np.asarray(demo.hand_valid, bool)
    obj_valid = np.asarray(demo.object_valid, bool) & np.isfinite(demo.object_poses).all(axis=(1, 2))
    pads = pad_vertex_sets(demo.hand_label)
    gaps_before = finger_gaps(demo.hand_vertices, hand_valid, demo.hand_label, demo.object_poses, obj_valid, surface,
                              cfg.contact_fraction)

    moving = object_motion(demo.object_poses, obj_valid, centroid, fps, cfg.window)
    with np.errstate(all="ignore"):
        min_gap = np.where(np.isfinite(gaps_before).any(axis=1), np.nanmin(np.where(np.isfinite(gaps_before),
                                                                                   gaps_before, np.inf), axis=1), np.nan)
    W = active_window(moving, min_gap, cfg.window)
    if not moving.any():
        notes.append("the object never moves: the window is the frames with the hand near it")

    # Candidate fingers: the thumb, the opposing finger and every finger that is near the object in W.
    med = _median_over(gaps_before, W)
    candidates = np.zeros(5, bool)
    opposing = -1
    if W.any() and np.isfinite(med).any():
        candidates[0] = True
        others = np.where(np.isfinite(med[1:]), med[1:], np.inf)
        opposing = int(np.argmin(others)) + 1
        candidates[opposing] = True
        candidates |= np.nan_to_num(med, nan=np.inf) < rc.candidate_gap

    proj = bounded_projection(demo.hand_vertices, hand_valid, demo.hand_finger, demo.hand_chain_weight, pads,
                              demo.object_poses, obj_valid, W, candidates, surface, cfg.projection,
                              cfg.contact_fraction)
    gaps_after = finger_gaps(proj.vertices, hand_valid, demo.hand_label, demo.object_poses, obj_valid, surface,
                             cfg.contact_fraction)
    norms = proj.norms
    with np.errstate(invalid="ignore"):
        recoverable = (gaps_after < rc.eps_gap) & (norms < rc.eps_delta) & proj.projected[:, None]
    recoverable &= candidates[None, :]
    nW = int(W.sum())
    q_rec = np.full(5, np.nan)
    if nW:
        q_rec[candidates] = recoverable[W][:, candidates].sum(axis=0) / nW

    state = np.full((T, 5), int(ContactState.OUTSIDE), np.int8)
    state[W] = int(ContactState.FREE)
    state[W & ~proj.projected] = int(ContactState.INVALID)
    with np.errstate(invalid="ignore"):
        before_ok = gaps_before < rc.eps_gap
    for f in np.flatnonzero(candidates):
        rows = W & proj.projected
        state[rows, f] = np.where(recoverable[rows, f],
                                  np.where(before_ok[rows, f], int(ContactState.CONTACT), int(ContactState.REPAIRED)),
                                  int(ContactState.UNRECOVERABLE))

    # Residuals after repair.
    rows = W & proj.projected
    pen_before = penetration_depths(demo.hand_vertices, rows, demo.object_poses, surface,
                                    cfg.projection.penetration_tolerance, rc.penetration_vertices)
    pen_after = penetration_depths(proj.vertices, rows, demo.object_poses, surface,
                                   cfg.projection.penetration_tolerance, rc.penetration_vertices)
    cand_after = gaps_after[rows][:, candidates]
    cand_after = cand_after[np.isfinite(cand_after)]
    r_gap = float(np.mean(np.maximum(cand_after - rc.eps_gap, 0.0))) / sc.residual_scale if len(cand_after) else 0.0
    pa = pen_after[rows]
    r_pen = float(np.mean(pa)) / sc.residual_scale if len(pa) else 0.0
    R_after = r_gap + r_pen
    cand_norms = norms[rows][:, candidates]
    B_repair = float(np.median(cand_norms)) / cfg.projection.delta_max if cand_norms.size else 0.0

    # Unresolved failures.
    evidence_ok = [x is not None for x in (evidence.status, evidence.residual_mm)]
    if not all(evidence_ok):
        notes.append("no tracker status/report: object tracking judged from the pose trajectory only")
    track_failure, track_causes = tracking_failures(demo.object_poses, obj_valid, centroid, fps, evidence,
                                                    cfg.tracking)
    artic_failure, artic_causes = implausible_articulation(demo.hand_joints, hand_valid,
                                                           str(demo.header.get("hand", "right")), cfg.articulation)
    u_track = float(track_failure.mean()) if T else 0.0
    hand_in_W = W & hand_valid
    u_artic = float((artic_failure & hand_in_W).sum() / hand_in_W.sum()) if hand_in_W.any() else 0.0
    motion_without_contact = moving & ~recoverable.any(axis=1)
    u_motion = float(motion_without_contact.sum() / moving.sum()) if moving.any() else 0.0
    if not W.any():
        notes.append("no active manipulation window: nothing to assess")
        u_motion = 1.0
    U = u_track + u_artic + u_motion

    contributions = {
        "residual_gap": sc.alpha * r_gap, "residual_penetration": sc.alpha * r_pen, "repair_budget": sc.beta * B_repair,
        "object_tracking": sc.gamma * u_track, "hand_articulation": sc.gamma * u_artic,
        "object_motion_without_contact": sc.gamma * u_motion,
    }
    exponent = sum(contributions.values())
    score = float(np.exp(-exponent))
    decision = decide(score, cfg)
    # Attribution: the terms that move Q below the accept threshold, largest first (none for an accepted demo).
    attribution: list[str] = []
    if decision != "accept":
        budget = -np.log(max(sc.accept_score, 1e-12))
        ranked = sorted(contributions.items(), key=lambda kv: -kv[1])
        attribution = [k for k, v in ranked if v > 0.1 * budget] or [ranked[0][0]]
    terms = {"R_after": R_after, "r_gap": r_gap, "r_pen": r_pen, "B_repair": B_repair, "U_unresolved": U,
             "u_track": u_track, "u_articulation": u_artic, "u_motion": u_motion}
    gaps_ref = None
    if reference_vertices is not None:
        gaps_ref = finger_gaps(reference_vertices, hand_valid & np.isfinite(reference_vertices).all(axis=(1, 2)),
                               demo.hand_label, demo.object_poses, obj_valid, surface, cfg.contact_fraction)
    return QualityAssessment(
        decision=decision, score=score, terms=terms, contributions=contributions, attribution=attribution,
        candidates=candidates, opposing_finger=opposing, q_rec=q_rec, gaps_before=gaps_before, gaps_after=gaps_after,
        projection=proj, recoverable=recoverable, state=state, window=W, moving=moving, track_failure=track_failure,
        track_causes=track_causes, articulation_failure=artic_failure, articulation_causes=artic_causes,
        motion_without_contact=motion_without_contact, penetration_before=pen_before, penetration_after=pen_after,
        gaps_reference=gaps_ref, notes=notes)
