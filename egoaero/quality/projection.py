"""The bounded projection of the paper's bounded-recoverability equation:

    x* = argmin_x E_contact(x) + E_pen(x) + E_temp(x) + lambda ||x - x0||^2,   ||Delta H_t^f|| <= delta_max,  O_t = O_t^0.

x is the hand; the object trajectory and the hand articulation are fixed. The correction of finger f in frame t is
one translation Delta H_t^f (3,) applied to the finger's vertices with their finger-chain weights,
v_i* = v_i + alpha_i Delta H_t^f (tip ~1, base ~0; palm and wrist do not move) -- a local, interpretable repair that
cannot move the wrist or re-pose the hand.

    E_contact = w_c sum_{f in C} ReLU(g_t^f - g_target)^2       (g_t^f: the pad's median signed distance)
    E_pen     = w_p sum_f 1/|P_f| sum_{i in f, s_i < -eps} (s_i + eps)^2 (finger vertices deeper than eps)
    E_temp    = w_t sum_f ||Delta_t^f - Delta_{t-1}^f||^2          (consecutive frames of the window)

Solved by Gauss-Newton sweeps: each sweep re-finds the nearest object surface points (signed distance
s(x) = (x - pi(x))^T n), linearizes s(v + alpha Delta) ~ s + alpha n^T Delta, solves each (t, f) block's 3x3 normal
equations with its temporal neighbours held (Jacobi) and projects the result onto the ball ||Delta|| <= delta_max.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.geometry.se3 import inverse
from egoaero.contact.gaps import contact_count
from egoaero.geometry.surface import SurfaceSamples
from egoaero.quality.config import ProjectionConfig


@dataclass(frozen=True)
class Projection:
    """Result of :func:`bounded_projection` (T frames).

    correction: (T,5,3) Delta H_t^f, table frame, metres (0 outside the projected frames).
    vertices: (T,V,3) the projected hand vertices v*, table frame (NaN where the hand is not valid).
    projected: (T,) bool, the frames the projection ran on (window, hand and object valid).
    """

    correction: np.ndarray
    vertices: np.ndarray
    projected: np.ndarray

    @property
    def norms(self) -> np.ndarray:
        """(T,5) ||Delta H_t^f||, metres."""
        return np.linalg.norm(self.correction, axis=-1)


def _clip_ball(delta: np.ndarray, radius: float) -> np.ndarray:
    n = np.linalg.norm(delta, axis=-1, keepdims=True)
    return delta * np.minimum(1.0, radius / np.maximum(n, 1e-12))


def bounded_projection(hand_vertices: np.ndarray, hand_valid: np.ndarray, hand_finger: np.ndarray,
                       hand_chain_weight: np.ndarray, pads: list[np.ndarray], object_poses: np.ndarray,
                       object_valid: np.ndarray, window: np.ndarray, candidates: np.ndarray,
                       surface: SurfaceSamples, cfg: ProjectionConfig, fraction: float) -> Projection:
    """Project the hand onto the nearest boundedly-corrected contact-consistent state.

    Args:
        hand_vertices: (T,V,3) table frame, metres; hand_valid: (T,) bool.
        hand_finger: (V,) int 0..4 thumb..little, -1 palm; hand_chain_weight: (V,) alpha in [0,1].
        pads: 5 arrays of pad vertex indices (thumb..little).
        object_poses: (T,4,4) object-to-table (never changed); object_valid: (T,) bool.
        window: (T,) bool, the active manipulation window W.
        candidates: (5,) bool, the fingers E_contact pulls toward the object.
        surface: object surface samples, object frame.
        fraction: a pad's gap is the mean signed distance of this fraction of its vertices nearest the object.
    """
    T, V, _ = hand_vertices.shape
    projected = np.asarray(window, bool) & np.asarray(hand_valid, bool) & np.asarray(object_valid, bool)
    correction = np.zeros((T, 5, 3))
    frames = np.flatnonzero(projected)
    out = np.array(hand_vertices, dtype=np.float64)
    if len(frames) == 0:
        return Projection(correction, out.astype(np.float32), projected)
    # Work in each frame's object frame: the object is fixed there, and norms do not change.
    inv = inverse(object_poses[frames])
    R, p = inv[:, :3, :3], inv[:, :3, 3]
    local = np.einsum("tij,tvj->tvi", R, out[frames]) + p[:, None]
    fingers = [np.flatnonzero(hand_finger == f) for f in range(5)]
    # pad positions inside each finger's vertex list
    pad_in = [np.flatnonzero(np.isin(fingers[f], pads[f])) for f in range(5)]
    alpha = [np.asarray(hand_chain_weight, float)[idx] for idx in fingers]
    n_f = len(frames)
    delta = np.zeros((n_f, 5, 3))  # object frame
    # temporal neighbours: consecutive projected frames
    prev_ok = np.zeros(n_f, bool)
    prev_ok[1:] = np.diff(frames) == 1
    next_ok = np.zeros(n_f, bool)
    next_ok[:-1] = prev_ok[1:]
    k_nb = prev_ok.astype(float) + next_ok.astype(float)
    eye = np.eye(3)
    for _ in range(cfg.iterations):
        new = delta.copy()
        for f in range(5):
            idx = fingers[f]
            if len(idx) == 0:
                continue
            a = alpha[f]
            cur = local[:, idx] + a[None, :, None] * delta[:, f][:, None]
            sd = surface.signed_distance(cur.reshape(-1, 3))
            s = sd.distance.reshape(n_f, len(idx))
            jac = a[None, :, None] * sd.normal.reshape(n_f, len(idx), 3)  # ds_i / dDelta
            A = np.zeros((n_f, 3, 3))
            b = np.zeros((n_f, 3))
            d0 = delta[:, f]
            if candidates[f] and len(pad_in[f]):
                # The pad's contact points (its vertices nearest the object) carry the gap and its Jacobian.
                sp, jp = s[:, pad_in[f]], jac[:, pad_in[f]]
                k = contact_count(sp.shape[1], fraction)
                near = np.argpartition(sp, k - 1, axis=1)[:, :k]
                rows = np.arange(n_f)[:, None]
                g = sp[rows, near].mean(axis=1)
                jc = jp[rows, near].mean(axis=1)
                r = g - cfg.target_gap
                on = r > 0
                # residual r(Delta) = r + jc . (Delta - d0)
                rc = np.where(on, r - np.einsum("ti,ti->t", jc, d0), 0.0)
                jc = jc * on[:, None]
                A += cfg.contact_weight * np.einsum("ti,tj->tij", jc, jc)
                b -= cfg.contact_weight * jc * rc[:, None]
            deep = s < -cfg.penetration_tolerance
            if deep.any():
                # each deep vertex weighs like 1/|pad| of the pad's contact term
                w = np.full(n_f, cfg.penetration_weight / max(len(pad_in[f]), 1))
                rp = np.where(deep, s + cfg.penetration_tolerance - np.einsum("tvi,ti->tv", jac, d0), 0.0)
                jp = jac * deep[..., None]
                A += w[:, None, None] * np.einsum("tvi,tvj->tij", jp, jp)
                b -= w[:, None] * np.einsum("tvi,tv->ti", jp, rp)
            nb = np.zeros((n_f, 3))
            nb[prev_ok] += delta[np.flatnonzero(prev_ok) - 1, f]
            nb[next_ok] += delta[np.flatnonzero(next_ok) + 1, f]
            A += (cfg.lam + cfg.temporal_weight * k_nb)[:, None, None] * eye
            b += cfg.temporal_weight * nb
            A += 1e-9 * eye  # lambda = 0 and no active term
            new[:, f] = np.linalg.solve(A, b[..., None])[..., 0]
        delta = _clip_ball(new, cfg.delta_max)
    # back to the table frame: a displacement rotates with the object
    Rt = object_poses[frames, :3, :3]
    correction[frames] = np.einsum("tij,tfj->tfi", Rt, delta)
    for f in range(5):
        idx = fingers[f]
        out[frames[:, None], idx[None, :]] += np.asarray(hand_chain_weight, float)[idx][None, :, None] \
            * correction[frames, f][:, None]
    return Projection(correction, out.astype(np.float32), projected)
