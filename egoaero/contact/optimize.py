"""Adaptive contact optimization (paper appendix "Details of Adaptive Contact Optimization").

A conservative geometry-level correction of the replay hand: the object pose, object mesh and the hand's
articulation are never touched; only the hand vertices V_t and joints J_t (table frame) move, by

    v_i' = v_i + Delta~_t + alpha_i^f delta~_t^f + r_t

with Delta~_t the smoothed, tapered whole-hand translation (|.| <= Delta_max), delta~_t^f the tapered local offset
(per frame, as the paper has it; cfg.finger_smoothing_window > 1 also smooths it) of the thumb and the frame's
opposing finger (|alpha delta| <= the finger bound; alpha the finger-chain weight, 0 on
the palm and at the finger base) and r_t the penetration push-back (|.| <= r_max). Rotation is disabled (the
paper's 0 deg default). Frames outside the active window W are returned bit for bit.

Signed distances are s_t(x) = (x - pi_t(x))^T n(pi_t(x)) against object surface samples (egoaero.contact.gaps).
A region's contact points C are its vertices nearest the object (the cfg.contact_fraction of them nearest in each
frame): a fingertip pad wraps around the finger, so only its object-facing part can touch, and pulling the whole
pad flush would push its nearest part deep into the object. The distance statistic D of a region is the mean
signed distance of its contact points; it is the per-finger gap of the contact report (the metrics contract's
contact block). The report also carries the pad medians (egoaero.contact.gaps.finger_gaps, what quality
assessment measures).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from egoaero.contact.config import ContactConfig
from egoaero.contact.gaps import batched_signed_distances, contact_count
from egoaero.contact.rollback import clip_norm, finger_rollback, global_rollback
from egoaero.contact.regions import THUMB, ContactRegions, joint_chain_weights, joint_fingers, select_opposing
from egoaero.contact.window import active_window, boundary_taper, smooth_on_segments
from egoaero.geometry.surface import SurfaceSamples

REGION_NAMES = ("thumb", "opposing", "thenar")


@dataclass(frozen=True)
class ContactResult:
    """The optimized replay geometry and the per-frame contact report (T frames, table frame, metres).

    Attributes:
        hand_vertices: (T,V,3) float32 optimized vertices (the input's dtype and NaNs kept).
        hand_joints: (T,21,3) optimized joints.
        report: arrays of the contact report (egoaero.pipeline.outputs.CONTACT_REPORT_KEYS and more; see
            :func:`optimize_contacts`).
        optimize_seconds: wall time of the correction itself (not the before/after measurements).
    """

    hand_vertices: np.ndarray
    hand_joints: np.ndarray
    report: dict[str, np.ndarray]
    optimize_seconds: float

    @property
    def active_frames(self) -> int:
        return int(self.report["active"].sum())


class _Measure:
    """Distances of the contact regions of the frames `frames` (a fixed vertex layout: pads then thenar)."""

    def __init__(self, regions: ContactRegions, surface: SurfaceSamples) -> None:
        self.regions, self.surface = regions, surface
        parts = list(regions.pads) + [regions.thenar]
        self.index = np.concatenate(parts).astype(np.int64)
        bounds = np.cumsum([0] + [len(p) for p in parts])
        self.slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]

    def __call__(self, verts: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """s (F,M) and normals (F,M,3) of the region vertices of F frames' vertices (F,V,3)."""
        return batched_signed_distances(verts[:, self.index], poses, self.surface)

    def medians(self, s: np.ndarray) -> np.ndarray:
        """(F,6) median signed distance of the 5 pads and the thenar (NaN for an empty region)."""
        out = np.full((len(s), 6), np.nan)
        for k, sl in enumerate(self.slices):
            if sl.stop > sl.start:
                out[:, k] = np.median(s[:, sl], axis=1)
        return out

    def patch(self, s: np.ndarray, n: np.ndarray, region: int, fraction: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A region's contact points: its ceil(fraction * m) vertices nearest to the object in each frame.

        Returns s (F,k), normals (F,k,3), hand vertex indices (F,k) and columns of the measure's layout (F,k) of
        those points (k = 0 for an empty region).
        """
        sl = self.slices[region]
        m = sl.stop - sl.start
        k = contact_count(m, fraction)
        if k == 0:
            empty = np.zeros((len(s), 0), np.int64)
            return np.zeros((len(s), 0)), np.zeros((len(s), 0, 3)), empty, empty
        part = np.argpartition(s[:, sl], k - 1, axis=1)[:, :k] if k < m else np.tile(np.arange(m), (len(s), 1))
        rows = np.arange(len(s))[:, None]
        return s[:, sl][rows, part], n[:, sl][rows, part], self.index[sl][part], sl.start + part

    def distances(self, s: np.ndarray, n: np.ndarray, fraction: float) -> np.ndarray:
        """(F,6) the distance statistic D of the 5 pads and the thenar: the mean signed distance of each region's
        contact points (NaN for an empty region)."""
        out = np.full((len(s), 6), np.nan)
        for k in range(6):
            ps = self.patch(s, n, k, fraction)[0]
            if ps.shape[1]:
                out[:, k] = ps.mean(axis=1)
        return out

    def pad(self, finger: int) -> slice:
        return self.slices[finger]

    @property
    def thenar(self) -> slice:
        return self.slices[5]


def _penetration(verts: np.ndarray, poses: np.ndarray, surface: SurfaceSamples, radius: float) -> np.ndarray:
    """(F,) deepest penetration ReLU(-s) of any hand vertex within `radius` of the surface, metres."""
    s, _ = batched_signed_distances(verts, poses, surface, radius)
    return np.maximum(-np.min(s, axis=1), 0.0) if s.shape[1] else np.zeros(len(s))


def whole_hand_translation(s: np.ndarray, n: np.ndarray, measure: _Measure, opposing: np.ndarray,
                           cfg: ContactConfig) -> np.ndarray:
    """Delta_t^global (F,3): the weighted mean of the three regions' attraction directions
    d_t^k = 1/|C| sum_{x in C} -n(pi(x)) ReLU(s(x) - g_k) over each region's contact points C, clipped to Delta_max.

    The thenar counts only where it is already within cfg.thenar_max_distance (a pinch keeps the palm off the
    object; pulling it in would drive the fingers into the object). Regions without vertices weigh 0.

    Args:
        s, n: (F,M) signed distances and (F,M,3) normals (table frame) of the region vertices (measure's layout).
        opposing: (F,) int 1..4.
    """
    F = len(s)
    rows = np.arange(F)
    d = np.zeros((F, 3, 3))
    w = np.tile(np.asarray(cfg.region_weights, float), (F, 1))
    stat = np.full((F, 3), np.nan)
    for f in range(5):
        sel = np.ones(F, bool) if f == THUMB else opposing == f
        ps, pn, _, _ = measure.patch(s[sel], n[sel], f, cfg.contact_fraction)
        if ps.shape[1] and sel.any():
            k = 0 if f == THUMB else 1
            d[rows[sel], k] = (-pn * np.maximum(ps - cfg.contact_gap, 0.0)[..., None]).mean(axis=1)
            stat[rows[sel], k] = ps.mean(axis=1)
    ps, pn, _, _ = measure.patch(s, n, 5, cfg.contact_fraction)
    if ps.shape[1]:
        d[:, 2] = (-pn * np.maximum(ps - cfg.thenar_gap, 0.0)[..., None]).mean(axis=1)
        stat[:, 2] = ps.mean(axis=1)
    w[:, :2] *= np.isfinite(stat[:, :2])
    w[:, 2] *= np.where(np.isfinite(stat[:, 2]), stat[:, 2], np.inf) < cfg.thenar_max_distance
    total = w.sum(axis=1, keepdims=True)
    raw = np.divide((w[..., None] * d).sum(axis=1), total, out=np.zeros((F, 3)), where=total > 0)
    return clip_norm(raw, cfg.max_translation)


def finger_offsets(verts: np.ndarray, poses: np.ndarray, measure: _Measure, opposing: np.ndarray,
                   cfg: ContactConfig) -> np.ndarray:
    """delta_t^f (F,5,3) for the thumb and the frame's opposing finger (0 for the other fingers), measured on the
    hand vertices (F,V,3) after the whole-hand translation.

    Each moves its contact points so their distance statistic D_f reaches the contact gap: a floating pad moves
    toward the nearest surface points pi(x) (by D_f - g of the way), a penetrating one out along their mean normal.
    Toward pi(x) rather than along the normal because a fingertip on a rim or an edge would slide along the
    normal of one face past the edge and float over the next. Dividing by the contact points' mean chain weight
    alpha_bar makes the contact points, not the fingertip, arrive. Clipped so no vertex moves more than the
    finger bound (alpha <= 1).
    """
    F = len(verts)
    out = np.zeros((F, 5, 3))
    rows = np.arange(F)
    alpha = measure.regions.chain_weight
    s, n, pi = batched_signed_distances(verts[:, measure.index], poses, measure.surface, nearest=True)
    for f in range(5):
        sel = np.ones(F, bool) if f == THUMB else opposing == f
        if not sel.any():
            continue
        ps, pn, idx, cols = measure.patch(s[sel], n[sel], f, cfg.contact_fraction)
        if not ps.shape[1]:
            continue
        r = np.arange(int(sel.sum()))[:, None]
        x = verts[sel][r, idx]
        p = pi[sel][r, cols]
        d_stat = ps.mean(axis=1)
        a = np.maximum(alpha[idx].mean(axis=1), 0.1)
        toward = (p - x).mean(axis=1)
        dist = np.linalg.norm(toward, axis=1, keepdims=True)
        pull = toward * (np.maximum(d_stat - cfg.contact_gap, 0.0)[:, None] / np.maximum(dist, 1e-9))
        nb = pn.mean(axis=1)
        nb /= np.maximum(np.linalg.norm(nb, axis=1, keepdims=True), 1e-12)
        push = -nb * np.minimum(d_stat - cfg.contact_gap, 0.0)[:, None]
        out[rows[sel], f] = (pull + push) / a[:, None]
    return clip_norm(out, cfg.max_finger_offset)


def optimize_contacts(hand_vertices: np.ndarray, hand_joints: np.ndarray, hand_valid: np.ndarray,
                      object_poses: np.ndarray, object_valid: np.ndarray, regions: ContactRegions,
                      surface: SurfaceSamples, cfg: ContactConfig, stage_prior: np.ndarray | None = None
                      ) -> ContactResult:
    """Run the adaptive contact optimization over a demo (or only measure, when cfg.enabled is false).

    Args:
        hand_vertices: (T,V,3) table frame, metres (NaN where not valid). hand_joints: (T,21,3) table frame.
        hand_valid, object_valid: (T,) bool. object_poses: (T,4,4) object-to-table.
        regions: the hand's contact regions and chain weights. surface: object surface samples, object frame.
        stage_prior: optional (T,) bool grasp/move/place frames (padded by cfg.window.stage_padding).

    Returns:
        ContactResult; its report holds (T frames; distances NaN where the frame has no hand or object pose):
        gaps_before/gaps_after (T,5) the distance statistic D_f thumb..little (mean signed distance of each pad's
        contact points; the metrics contract's gaps); pad_median_before/_after (T,5) the pad medians
        (egoaero.contact.gaps.finger_gaps); region_before/region_after (T,3) D of the thumb, the opposing finger and the
        thenar; grasp (T,) bool (active frames past the boundary transition); active (T,) bool W;
        taper (T,) b_t; opposing_finger (T,) int 1..4 (0 without a pose); penetration_before/_after (T,) deepest
        ReLU(-s) of any hand vertex; wrist_before/_after (T,3); translation_raw (T,3) Delta^global (clipped,
        before smoothing); translation (T,3) Delta~; finger_offsets (T,5,3) delta~ per finger (the contact offsets);
        finger_rollback (T,5,3) the per-finger penetration push-back (egoaero.contact.rollback); pushback (T,3) r;
        all corrections 0 outside W.
    """
    verts_in = np.asarray(hand_vertices)
    joints_in = np.asarray(hand_joints, float)
    T = len(verts_in)
    poses = np.asarray(object_poses, float)
    ok = (np.asarray(hand_valid, bool) & np.asarray(object_valid, bool)
          & np.isfinite(verts_in.reshape(T, -1)).all(axis=1) & np.isfinite(poses.reshape(T, -1)).all(axis=1))
    measure = _Measure(regions, surface)
    okf = np.flatnonzero(ok)

    med_before = np.full((T, 6), np.nan)
    dist_before = np.full((T, 6), np.nan)
    s0 = np.zeros((0, len(measure.index)))
    n0 = np.zeros((0, len(measure.index), 3))
    if len(okf):
        s0, n0 = measure(verts_in[okf].astype(float), poses[okf])
        med_before[okf] = measure.medians(s0)
        dist_before[okf] = measure.distances(s0, n0, cfg.contact_fraction)
    pad_before = dist_before[:, :5]
    finite = np.where(np.isfinite(pad_before), pad_before, np.inf)
    # Hand-object distance for the window: a grasp needs the thumb and an opposing finger near the object (one
    # finger brushing it during an approach is no manipulation).
    grasp_distance = np.maximum(finite[:, THUMB], finite[:, 1:].min(axis=1))
    active = active_window(ok, ok, np.where(ok, grasp_distance, np.nan), cfg.window, stage_prior) & ok
    taper = boundary_taper(active, cfg.taper_frames)
    opposing = np.zeros(T, np.int64)
    opposing[okf] = select_opposing(pad_before[okf])

    verts = verts_in.copy()
    joints = joints_in.copy()
    translation_raw = np.zeros((T, 3))
    translation = np.zeros((T, 3))
    offsets = np.zeros((T, 5, 3))
    pushback = np.zeros((T, 3))
    rollback = np.zeros((T, 5, 3))
    t0 = time.perf_counter()
    act = np.flatnonzero(active)
    if cfg.enabled and len(act):
        pos = np.searchsorted(okf, act)  # rows of the before-measurements for the active frames
        opp = opposing[act]
        translation_raw[act] = whole_hand_translation(s0[pos], n0[pos], measure, opp, cfg)
        translation = smooth_on_segments(translation_raw, active, cfg.smoothing_window, taper)
        v1 = verts_in[act].astype(float) + translation[act][:, None]
        vf = np.clip(regions.finger, 0, 4)
        v_alpha = regions.chain_weight * (regions.finger >= 0)
        raw_offsets = np.zeros((T, 5, 3))
        step = np.zeros((len(act), 5, 3))
        for _ in range(cfg.finger_iterations):
            # Re-measured on the moved fingers: the nearest surface points change as a pad slides over a curved
            # rim or an edge, so the offsets are solved again from where the last step left the pads.
            moved = v1 + v_alpha[None, :, None] * step[:, vf]
            step = clip_norm(step + finger_offsets(moved, poses[act], measure, opp, cfg), cfg.max_finger_offset)
        raw_offsets[act] = step
        present = np.zeros((T, 5), bool)
        present[act, THUMB] = True
        present[act, opp] = True
        offsets = smooth_on_segments(raw_offsets, active, cfg.finger_smoothing_window, taper, present)
        local = offsets[act]
        v2 = v1 + v_alpha[None, :, None] * local[:, vf]
        # The whole-hand push first, from the points local offsets cannot move (palm, finger bases); then each
        # finger's own push from where the hand now is (egoaero.contact.rollback).
        rigid = v_alpha < cfg.rollback_alpha_max if cfg.finger_rollback else np.ones(len(v_alpha), bool)
        r = global_rollback(v2[:, rigid], poses[act], surface, cfg)
        # The whole-hand bound holds for the final geometry: translation plus push-back together stay <= Delta_max.
        r = clip_norm(translation[act] + r, cfg.max_translation) - translation[act]
        pushback[act] = r
        if cfg.finger_rollback:
            rollback[act] = finger_rollback(v2 + r[:, None], poses[act], surface, regions.finger, v_alpha, local, cfg)
            local = local + rollback[act]
            v2 = v1 + v_alpha[None, :, None] * local[:, vf]
        jf = joint_fingers()
        j_alpha = joint_chain_weights(joints_in[act]) * (jf >= 0)
        j2 = joints_in[act] + translation[act][:, None] + j_alpha[..., None] * local[:, np.clip(jf, 0, 4)]
        verts[act] = (v2 + r[:, None]).astype(verts_in.dtype)
        joints[act] = j2 + r[:, None]
    seconds = time.perf_counter() - t0

    med_after = med_before.copy()
    dist_after = dist_before.copy()
    pen_before = np.full(T, np.nan)
    pen_after = np.full(T, np.nan)
    if len(okf):
        pen_before[okf] = _penetration(verts_in[okf].astype(float), poses[okf], surface, cfg.pushback_radius)
        if cfg.enabled and len(act):
            s3, n3 = measure(verts[act].astype(float), poses[act])
            med_after[act] = measure.medians(s3)
            dist_after[act] = measure.distances(s3, n3, cfg.contact_fraction)
            pen_after[okf] = pen_before[okf]
            pen_after[act] = _penetration(verts[act].astype(float), poses[act], surface, cfg.pushback_radius)
        else:
            pen_after = pen_before.copy()

    def regions3(med: np.ndarray) -> np.ndarray:
        out = np.full((T, 3), np.nan)
        out[:, 0] = med[:, THUMB]
        out[okf, 1] = med[okf, opposing[okf]]
        out[:, 2] = med[:, 5]
        return out

    report = {
        "gaps_before": dist_before[:, :5], "gaps_after": dist_after[:, :5],
        "pad_median_before": med_before[:, :5], "pad_median_after": med_after[:, :5],
        "region_before": regions3(dist_before), "region_after": regions3(dist_after),
        "grasp": active & (taper >= 1.0), "active": active, "taper": taper, "opposing_finger": opposing,
        "penetration_before": pen_before, "penetration_after": pen_after,
        "wrist_before": joints_in[:, 0].copy(), "wrist_after": joints[:, 0].copy(),
        "translation_raw": translation_raw, "translation": translation, "finger_offsets": offsets,
        "pushback": pushback, "finger_rollback": rollback,
    }
    return ContactResult(hand_vertices=verts, hand_joints=joints, report=report, optimize_seconds=seconds)
