"""The open hand (egoaero.hand.model.OpenHand) fitted to 21 joints per frame, so that joints-only estimates get
a mesh, region labels and finger-chain weights like every other hand source.

Per sequence, the hand's scale is the median ratio of the observed to the rest bone lengths (articulation keeps
lengths). Per frame, the global pose (rotation vector + translation) and the 15 bone rotations are found by
least squares (scipy) on the joint positions, with a small prior pulling bone rotations toward zero: twist about
a bone's own axis does not move any joint, and the prior picks the untwisted solution. Each frame starts from the
previous frame's solution (or from a Kabsch fit of the palm joints), which keeps the solutions continuous.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from egoaero.geometry import so3
from egoaero.geometry.align import kabsch
from egoaero.hand.config import FitConfig
from egoaero.hand.model import HandShape, OpenHand
from egoaero.hand.skeleton import BONE_PARENTS, FINGER_KEYPOINTS, NUM_BONES, NUM_KEYPOINTS

# Keypoints that move with the palm alone (wrist, thumb CMC, four finger MCPs): the rigid initialisation.
PALM_KEYPOINTS = (0, 1, 5, 9, 13, 17)
_NUM_PARAMS = 6 + 3 * (NUM_BONES - 1)
_EPS = 1e-6  # finite-difference step (radians, metres)


def _segments() -> list[tuple[int, int]]:
    """Keypoint pairs a rigid articulation keeps at a fixed distance (wrist-to-base and along each finger)."""
    pairs = []
    for kps in FINGER_KEYPOINTS.values():
        pairs.append((0, kps[0]))
        pairs.extend(zip(kps[:-1], kps[1:]))
    return pairs


def estimate_scale(joints: np.ndarray, valid: np.ndarray) -> float:
    """OpenHand scale that matches observed bone lengths: median over valid frames and segments of observed /
    rest length. joints: (T,21,3) metres (any frame); valid: (T,) bool. 1.0 without a valid frame."""
    if not valid.any():
        return 1.0
    rest = OpenHand().rest_joints()
    a, b = np.array(_segments()).T
    observed = np.linalg.norm(joints[valid][:, a] - joints[valid][:, b], axis=-1)
    ratio = observed / np.linalg.norm(rest[a] - rest[b], axis=-1)
    return float(np.median(ratio))


class _Kinematics:
    """Keypoints of an OpenHand for batched parameter vectors (the bone chain of OpenHand.forward without the
    mesh, which fitting does not need)."""

    def __init__(self, hand: OpenHand) -> None:
        self.hand = hand
        rest = np.tile(np.eye(4), (NUM_BONES, 1, 1))
        rest[:, :3, :3] = hand.rest_rotations
        rest[:, :3, 3] = hand.rest_heads
        self.rel = np.tile(np.eye(4), (NUM_BONES, 1, 1))
        for bone in range(1, NUM_BONES):
            p = BONE_PARENTS[bone]
            self.rel[bone, :3, :3] = rest[p, :3, :3].T @ rest[bone, :3, :3]
            self.rel[bone, :3, 3] = rest[p, :3, :3].T @ (rest[bone, :3, 3] - rest[p, :3, 3])

    def keypoints(self, params: np.ndarray) -> np.ndarray:
        """params (B,51): global rotation vector, translation (metres), 15 bone rotation vectors -> (B,21,3)."""
        B = len(params)
        bones = np.zeros((B, NUM_BONES, 4, 4))
        bones[:, 0] = np.eye(4)
        bones[:, 0, :3, :3] = so3.exp(params[:, :3])
        bones[:, 0, :3, 3] = params[:, 3:6]
        local = so3.exp(params[:, 6:].reshape(B, NUM_BONES - 1, 3))
        for bone in range(1, NUM_BONES):
            t = bones[:, BONE_PARENTS[bone]] @ self.rel[bone]
            t[:, :3, :3] = t[:, :3, :3] @ local[:, bone - 1]
            bones[:, bone] = t
        return self.hand._keypoints(bones)


@dataclass(frozen=True)
class HandFit:
    """OpenHand fitted to joints, camera frame, metres.

    hand: the scaled OpenHand (a right hand; `mirrored` says the fit ran on x-mirrored joints for a left hand).
    global_pose: (T,4,4) hand-to-camera in the fitted (possibly mirrored) frame, NaN where invalid.
    rotvecs: (T,16,3) bone rotation vectors, radians (entry 0 unused), NaN where invalid.
    vertices: (T,V,3), joints: (T,21,3) the posed hand in the camera frame (mirrored back), NaN where invalid.
    faces: (F,3) int, wound outward in the camera frame.
    residual_mm: (T,) RMS distance of the fitted to the observed joints, mm (NaN where invalid).
    """

    hand: OpenHand
    mirrored: bool
    global_pose: np.ndarray
    rotvecs: np.ndarray
    vertices: np.ndarray
    joints: np.ndarray
    faces: np.ndarray
    residual_mm: np.ndarray


def _initial(kin: _Kinematics, observed: np.ndarray) -> np.ndarray:
    rest = kin.hand.rest_joints()
    idx = list(PALM_KEYPOINTS)
    R, t = kabsch(rest[idx], observed[idx])
    x = np.zeros(_NUM_PARAMS)
    x[:3], x[3:6] = so3.log(R), t
    return x


def fit_open_hand(joints: np.ndarray, valid: np.ndarray, cfg: FitConfig, is_rhand: bool = True) -> HandFit:
    """Fit the open hand to joints (T,21,3) (camera frame, metres, MANO order) on the frames where valid (T,)."""
    joints = np.asarray(joints, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    T = len(joints)
    sign = np.array([1.0 if is_rhand else -1.0, 1.0, 1.0])  # OpenHand is a right hand: fit a left one mirrored
    target = joints * sign
    hand = OpenHand(HandShape(scale=estimate_scale(target, valid)))
    kin = _Kinematics(hand)
    prior = float(cfg.articulation_prior)
    params = np.full((T, _NUM_PARAMS), np.nan)
    residual = np.full(T, np.nan)

    def fun(x: np.ndarray, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([(kin.keypoints(x[None])[0] - obs).ravel(), prior * x[6:]])

    def jac(x: np.ndarray, obs: np.ndarray) -> np.ndarray:
        # All 51 forward differences in one batched kinematics call.
        X = x[None] + _EPS * np.eye(_NUM_PARAMS)
        base = kin.keypoints(x[None])[0].ravel()
        dk = (kin.keypoints(X).reshape(_NUM_PARAMS, -1) - base) / _EPS
        return np.concatenate([dk.T, np.hstack([np.zeros((3 * (NUM_BONES - 1), 6)), prior * np.eye(45)])])

    previous: np.ndarray | None = None
    for t in np.flatnonzero(valid):
        x0 = previous if previous is not None else _initial(kin, target[t])
        sol = least_squares(fun, x0, jac=jac, args=(target[t],), method="lm", max_nfev=cfg.iterations * 2)
        if np.linalg.norm(sol.fun[: 3 * NUM_KEYPOINTS]) > 0.02 * np.sqrt(NUM_KEYPOINTS) and previous is not None:
            # A fast motion left the warm start in a bad basin: restart from the palm's rigid fit.
            retry = least_squares(fun, _initial(kin, target[t]), jac=jac, args=(target[t],), method="lm",
                                  max_nfev=cfg.iterations * 2)
            sol = retry if retry.cost < sol.cost else sol
        params[t] = sol.x
        err = sol.fun[: 3 * NUM_KEYPOINTS].reshape(NUM_KEYPOINTS, 3)
        residual[t] = 1e3 * float(np.sqrt((err**2).sum(axis=1).mean()))
        previous = sol.x if t + 1 < T and valid[t + 1] else None

    global_pose = np.full((T, 4, 4), np.nan)
    rotvecs = np.full((T, NUM_BONES, 3), np.nan)
    vertices = np.full((T, hand.num_vertices, 3), np.nan)
    out_joints = np.full((T, NUM_KEYPOINTS, 3), np.nan)
    if valid.any():
        p = params[valid]
        pose = np.tile(np.eye(4), (len(p), 1, 1))
        pose[:, :3, :3], pose[:, :3, 3] = so3.exp(p[:, :3]), p[:, 3:6]
        rv = np.concatenate([np.zeros((len(p), 1, 3)), p[:, 6:].reshape(len(p), NUM_BONES - 1, 3)], axis=1)
        state = hand.forward(pose, rv)
        global_pose[valid], rotvecs[valid] = pose, rv
        vertices[valid], out_joints[valid] = state.vertices * sign, state.joints * sign
    faces = hand.faces if is_rhand else hand.faces[:, ::-1].copy()  # mirroring flips the winding
    return HandFit(hand=hand, mirrored=not is_rhand, global_pose=global_pose, rotvecs=rotvecs, vertices=vertices,
                   joints=out_joints, faces=faces, residual_mm=residual)
