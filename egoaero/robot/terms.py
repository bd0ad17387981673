"""EgoAeroTrack-v1's per-step arithmetic, written once for numpy and for torch: the tracking errors, the stage I/II
observation extras and the paper's reward terms (appendix "Reward Definitions").

The single CPU env runs these on numpy arrays: each torch call on a tiny CPU tensor costs 3-37 µs and a step made
about 150 of them, a third of a bare step's time. The GPU env runs the same functions batched on torch tensors.
Only operations both libraries spell alike are used (operators, indexing, reshape, sum/mean over a positional axis);
`xp_of` names the module where a function call is needed.

Shapes: N envs, K robot keypoints (5 tips, then the intermediate ones), T reference frames; positions in the table
frame, metres; rotations as (3,3) matrices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from egoaero.robot.config import RewardConfig

Array = Any  # np.ndarray or torch.Tensor, one kind throughout a call


def xp_of(x: Array):
    """numpy or torch, whichever `x` belongs to."""
    return torch if isinstance(x, torch.Tensor) else np


def clip(x: Array, lo: float | None, hi: float | None = None) -> Array:
    """x clipped to [lo, hi] (None: unbounded). np.clip costs ~9 µs on a tiny array, its minimum/maximum ~1 µs."""
    if isinstance(x, torch.Tensor):
        return torch.clamp(x, lo, hi)
    if lo is not None:
        x = np.maximum(x, lo)
    return x if hi is None else np.minimum(x, hi)


def rotation_distance(Ra: Array, Rb: Array) -> Array:
    """(N,) geodesic angle, radians, between rotation matrices (N,3,3)."""
    c = ((Ra * Rb).sum((-2, -1)) - 1.0) / 2.0  # trace(Ra^T Rb); einsum costs 3x more on tiny CPU tensors
    return xp_of(Ra).arccos(clip(c, -1.0, 1.0))


def six_d(R: Array) -> Array:
    """(...,6) the first two columns of rotation matrices (...,3,3), a continuous rotation code."""
    return R[..., :, :2].reshape(*R.shape[:-2], 6)


def squared_norm(x: Array) -> Array:
    """(...) squared Euclidean norm over the last axis."""
    return (x * x).sum(-1)


def mean_last(x: Array) -> Array:
    """(...) mean over the last axis, as a sum: numpy's mean costs 10 µs on a tiny array, its sum 2."""
    return x.sum(-1) / x.shape[-1]


def norm(x: Array) -> Array:
    """(...) Euclidean norm over the last axis."""
    return xp_of(x).sqrt(squared_norm(x))


@dataclass
class Reference:
    """A task's reference rows (T frames, invalid frames held), all numpy or all torch.

    object_pos (T,3), object_R (T,3,3), object_vel (T,3) m/s; wrist_pos (T,3), wrist_R (T,3,3), wrist_vel (T,3) of the
    human palm frame; keypoints (T,K,3) human keypoints matching the robot's rows, tips = keypoints[:, :5];
    robot_qpos (T,D) retargeted joints; finger_contact (T,5) bool and contact_weight (T,5) the same as 0/1 floats;
    wrist_code / object_code (T,9) position + 6-D rotation; phase (T,1) frame / (T - 1)."""

    object_pos: Array
    object_R: Array
    object_vel: Array
    wrist_pos: Array
    wrist_R: Array
    wrist_vel: Array
    keypoints: Array
    tips: Array
    robot_qpos: Array
    finger_contact: Array
    contact_weight: Array
    wrist_code: Array
    object_code: Array
    phase: Array

    @property
    def T(self) -> int:
        return int(self.object_pos.shape[0])

    def future(self, x: Array, frame: Array, ahead: Array) -> Array:
        """(N, len(ahead) * x[0].size) the rows of `x` (T,...) `ahead` (1,F) frames after each env's frame (N,),
        held at the last."""
        f = clip(frame[:, None] + ahead, 0, self.T - 1)
        return x[f].reshape(len(frame), -1)


@dataclass
class Measured:
    """One step's state, all numpy or all torch: frame (N,) int reference frame; object_matrix (N,4,4);
    keypoints (N,K,3); palm_position (N,3), palm_rotation (N,3,3) the robot's palm frame; in stage II also
    keypoint_distance (N,K) signed distances to the object surface (+inf far away), fingertip_force (N,5), N, and
    object_velocity (N,6), linear (m/s) then angular (rad/s)."""

    frame: Array
    object_matrix: Array
    keypoints: Array
    palm_position: Array
    palm_rotation: Array
    keypoint_distance: Array | None = None
    fingertip_force: Array | None = None
    object_velocity: Array | None = None


def tracking_errors(ref: Reference, m: Measured) -> tuple[Array, Array, Array]:
    """(N,) object position error (m), object rotation error (rad) and mean fingertip error (m)."""
    f, obj_T = m.frame, m.object_matrix
    return (norm(obj_T[:, :3, 3] - ref.object_pos[f]), rotation_distance(obj_T[:, :3, :3], ref.object_R[f]),
            mean_last(norm(m.keypoints[:, :5] - ref.tips[f])))


def non_contact_penetration(ref: Reference, m: Measured, keypoint_finger: Array) -> Array:
    """(N,) depth, metres, of the deepest keypoint inside the object among the fingers (keypoint_finger (K,) their
    index) the reference does not have in contact."""
    xp = xp_of(m.keypoint_distance)
    free = ~ref.finger_contact[m.frame][:, keypoint_finger]
    return clip(xp.amax(xp.where(free, -m.keypoint_distance, 0.0), 1), 0.0)


def observation_extra(ref: Reference, m: Measured, ahead: Array, residual_state: dict[str, Array] | None = None,
                      near: float = 0.05) -> dict[str, Array]:
    """The observation beyond proprioception: stage I's palm pose, keypoints and the next reference targets (human
    wrist and keypoints, retargeted joints); with `residual_state` (stage II: object_velocity (N,6), shape_code (P,))
    also the object's pose, velocity and next reference poses, its shape code and the fingertip distances (`near`
    standing in for +inf) and forces."""
    xp = xp_of(m.keypoints)
    f, N = m.frame, len(m.frame)
    obs = {
        "phase": ref.phase[f],
        "palm_pose": xp.concatenate([m.palm_position, six_d(m.palm_rotation)], axis=-1),
        "keypoints": m.keypoints.reshape(N, -1),
        "ref_wrist": ref.future(ref.wrist_code, f, ahead),
        "ref_keypoints": ref.future(ref.keypoints, f, ahead),
        "ref_robot_qpos": ref.future(ref.robot_qpos, f, ahead),
    }
    if residual_state is not None:
        obj_T = m.object_matrix
        code = residual_state["shape_code"]
        obs.update({
            "object_pose": xp.concatenate([obj_T[:, :3, 3], six_d(obj_T[:, :3, :3])], axis=-1),
            "object_velocity": residual_state["object_velocity"],
            "ref_object": ref.future(ref.object_code, f, ahead),
            "shape_code": xp.broadcast_to(code[None], (N, code.shape[0])),
            "fingertip_distance": clip(m.keypoint_distance[:, :5], None, near),  # +inf (far) -> near
            "fingertip_force": m.fingertip_force,
        })
    return obs


def reward_terms(w: RewardConfig, ref: Reference, m: Measured, action: Array, last_action: Array, palm_velocity: Array,
                 power: Array, object_velocity: Array | None = None, residual: Array | None = None
                 ) -> dict[str, Array]:
    """The paper's reward terms for the state `m` (each (N,)): r_wrist, r_finger, r_smooth and stage I's r_I
    ("tracking"); with `object_velocity` (N,3) (stage II) also r_obj, r_contact, r_res and the stage II total.

    action, last_action: (N,A) this and the previous control step's action; palm_velocity (N,3) m/s; power (N,)
    sum |tau * qdot| over the joints, W; residual (N,A) the residual action Delta a^R (None: zero)."""
    xp = xp_of(action)
    f = m.frame
    r_wrist = xp.exp(-w.lambda_p * squared_norm(m.palm_position - ref.wrist_pos[f])
                     - w.lambda_R * rotation_distance(m.palm_rotation, ref.wrist_R[f]) ** 2
                     - w.lambda_v * squared_norm(palm_velocity - ref.wrist_vel[f]))
    r_finger = mean_last(xp.exp(-w.lambda_k * squared_norm(m.keypoints - ref.keypoints[f])))
    r_smooth = xp.exp(-w.lambda_a * squared_norm(action - last_action) - w.lambda_tau * power)
    r_I = w.w_wrist * r_wrist + w.w_finger * r_finger + w.w_smooth * r_smooth
    terms = {"wrist": r_wrist, "finger": r_finger, "smooth": r_smooth, "tracking": r_I}
    if object_velocity is None:
        terms["total"] = r_I / (w.w_wrist + w.w_finger + w.w_smooth)
        return terms
    obj_T = m.object_matrix
    r_obj = xp.exp(-w.mu_p * squared_norm(obj_T[:, :3, 3] - ref.object_pos[f])
                   - w.mu_R * rotation_distance(obj_T[:, :3, :3], ref.object_R[f]) ** 2
                   - w.mu_v * squared_norm(object_velocity - ref.object_vel[f]))
    tip_d = m.keypoint_distance[:, :5]
    active = ref.contact_weight[f]
    per = xp.exp(-w.mu_d * clip(tip_d, 0.0) ** 2) * (1 - xp.exp(-w.mu_F * m.fingertip_force))
    n = active.sum(-1)
    # Frames whose reference has no finger in contact skip the term (weight 0).
    r_contact = xp.where(n > 0, (per * active).sum(-1) / clip(n, 1.0), 0.0)
    res_sq = 0.0 * n if residual is None else squared_norm(residual)
    r_res = xp.exp(-w.mu_res * res_sq)
    eta_c = w.eta_c * clip(n, 0.0, 1.0)  # n counts fingers: eta_c where any is in contact, else 0
    total = (w.eta_I * r_I + w.eta_o * r_obj + eta_c * r_contact + w.eta_res * r_res) / (
        w.eta_I + w.eta_o + eta_c + w.eta_res)
    terms.update(object=r_obj, contact=r_contact, residual=r_res, total=total)
    return terms
