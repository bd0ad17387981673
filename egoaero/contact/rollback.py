"""Penetration rollback (paper appendix "Details of Adaptive Contact Optimization", "Penetration rollback").

The paper's rollback is one global vector per frame,

    P_t = {x | s_t(x) < -epsilon},  depth(x) = ReLU(-epsilon - s_t(x)),
    r_t = clip(1/|P_t| sum_{x in P_t} depth(x) n(pi_t(x)), r_max),

applied to every hand vertex and joint (:func:`penetration_pushback`). Two things keep it from
suppressing the deep penetrations it is meant for, and both are handled here:

* The mean depth over P_t is smaller than the deepest point's, so after one push the deepest points are still
  inside. The formula is applied again on the pushed hand (cfg.rollback_iterations times), with the accumulated
  push bounded by r_max: each round the shallow points have left P_t, so the mean moves toward the deepest ones.
* A hand estimator's articulation error sinks single fingers into the object (a finger 1-2 cm deep while the
  thumb touches). A whole-hand push large enough for that finger lifts the thumb off, and r_max stops it anyway.
  With cfg.finger_rollback the whole-hand push is measured only on the points a local offset cannot move (the
  palm and the finger vertices with chain weight below cfg.rollback_alpha_max), and each finger then gets its
  own push (:func:`finger_rollback`) as a local offset weighted by the chain weights alpha_i (the paper's local
  finger correction form, v' = v + alpha_i delta^f), inside the local displacement bound together with the
  contact offsets. Rigid parts first, so a finger is not pushed out twice (once alone, once with the hand).
"""

from __future__ import annotations

import numpy as np

from egoaero.contact.config import ContactConfig
from egoaero.contact.gaps import batched_signed_distances
from egoaero.geometry.surface import SurfaceSamples

N_FINGERS = 5


def clip_norm(v: np.ndarray, bound: float) -> np.ndarray:
    """(...,3) vectors scaled down to norm <= bound (direction kept)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v * np.minimum(1.0, bound / np.maximum(n, 1e-12))


def _depths(s: np.ndarray, epsilon: float) -> np.ndarray:
    """depth(x) = ReLU(-epsilon - s) of signed distances s (+inf for unresolved points gives 0)."""
    return np.where(s < -epsilon, -epsilon - s, 0.0)


def penetration_pushback(s: np.ndarray, n: np.ndarray, cfg: ContactConfig) -> np.ndarray:
    """r_t (F,3) = clip(1/|P| sum_{x in P} depth(x) n(pi(x)), r_max): the paper's formula, one application; 0 where
    nothing penetrates deeper than epsilon.

    Args:
        s, n: (F,M) signed distances (+inf for unresolved points) and (F,M,3) normals, table frame.
    """
    depth = _depths(s, cfg.penetration_epsilon)
    count = (depth > 0).sum(axis=1, keepdims=True)
    r = np.divide((depth[..., None] * n).sum(axis=1), count, out=np.zeros((len(s), 3)), where=count > 0)
    return clip_norm(r, cfg.max_pushback)


def global_rollback(verts: np.ndarray, poses: np.ndarray, surface: SurfaceSamples, cfg: ContactConfig
                    ) -> np.ndarray:
    """r_t (F,3): the paper's push-back applied cfg.rollback_iterations times on the pushed hand, |r_t| <= r_max.

    Args:
        verts: (F,V,3) hand vertices, table frame, metres. poses: (F,4,4) object-to-table.
    """
    r = np.zeros((len(verts), 3))
    rows = np.arange(len(verts))  # re-measured are only the frames the last round pushed: the others stay put
    for _ in range(cfg.rollback_iterations):
        s, n = batched_signed_distances(verts[rows] + r[rows, None], poses[rows], surface, cfg.pushback_radius)
        step = penetration_pushback(s, n, cfg)
        pushed = step.any(axis=1)
        if not pushed.any():
            break
        rows, step = rows[pushed], step[pushed]
        r[rows] = clip_norm(r[rows] + step, cfg.max_pushback)
    return r


def finger_rollback(verts: np.ndarray, poses: np.ndarray, surface: SurfaceSamples, finger: np.ndarray,
                    alpha: np.ndarray, base: np.ndarray, cfg: ContactConfig) -> np.ndarray:
    """delta^pen (F,5,3): per-finger push-back of the finger vertices deeper than epsilon, applied as
    alpha_i delta^pen_f, such that |base_f + delta^pen_f| <= the local displacement bound.

    Each of the cfg.finger_rollback_iterations rounds is re-measured on the pushed fingers. A round's push is the
    least-squares delta moving each penetrating vertex by alpha_i delta along its normal, delta = sum alpha_i
    depth_i n_i / sum alpha_i^2: distal vertices dominate, so a finger whose base is inside is not flung out at
    the tip (the base is the whole-hand push's).

    Args:
        verts: (F,V,3) hand vertices (base offsets already applied), table frame. poses: (F,4,4) object-to-table.
        finger: (V,) int 0..4 per vertex (-1 palm). alpha: (V,) chain weights in [0,1].
        base: (F,5,3) the local offsets already in verts (the contact offsets), sharing the bound.
    """
    F = len(verts)
    idx = np.flatnonzero((finger >= 0) & (alpha > 0))
    out = np.zeros((F, N_FINGERS, 3))
    if not len(idx) or F == 0:
        return out
    vf, va = finger[idx], alpha[idx]
    rows = np.arange(F)  # re-measured are only the frames with a penetrating finger in the last round
    for _ in range(cfg.finger_rollback_iterations):
        moved = verts[rows][:, idx] + va[None, :, None] * out[rows][:, vf]
        s, n = batched_signed_distances(moved, poses[rows], surface, cfg.pushback_radius)
        depth = _depths(s, cfg.penetration_epsilon)
        hit = depth.any(axis=1)
        if not hit.any():
            break
        rows, depth, n = rows[hit], depth[hit], n[hit]
        step = np.zeros((len(rows), N_FINGERS, 3))
        for f in range(N_FINGERS):
            cols = np.flatnonzero(vf == f)
            a = va[cols] * (depth[:, cols] > 0)  # alpha_i on the penetrating vertices, 0 elsewhere
            push = ((a * depth[:, cols])[..., None] * n[:, cols]).sum(axis=1)
            norm = (a ** 2).sum(axis=1)
            step[:, f] = np.divide(push, norm[:, None], out=np.zeros((len(rows), 3)), where=norm[:, None] > 0)
        out[rows] = clip_norm(base[rows] + out[rows] + step, cfg.max_finger_offset) - base[rows]
    return out
