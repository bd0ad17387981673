"""Human hand (MANO-order joints, table frame) to a floating robot hand: the reference trajectory the task follows.

    wrist   the robot's palm frame (egoaero.robot.hand.palm_frames, built from its wrist and finger-base links)
            is placed on the human's palm frame: base pose H_t = P_t^human  inv(P^robot) H^robot, a fixed,
            documented hand-to-robot offset (the robot's base link as seen from its own palm frame). The floating
            root carries the whole pose (wrist pitch/yaw held at 0), as root xyz and intrinsic XYZ Euler angles,
            unwrapped over time (a jump of pi in a root target blows up the simulation), relative to a root frame
            (the articulation's mount) at the clip's mean root pose: the Euler chain then stays near 0, far from
            its gimbal lock (middle angle at +-90 deg), where the PD-driven root joints spin up and explode.
    fingers position retargeting: per frame, the driven finger joints q_t minimise
                sum_k w_k ||p_k(q_t) - x_k,t||^2 + lambda_t ||q_t - q_{t-1}||^2 (both neighbours, Jacobi)
            over the fingertips and intermediate keypoints (thumb MCP/IP, finger PIPs), in the table frame and
            unscaled (the robot has to touch where the human touched), inside the joint limits: projected
            Levenberg-Marquardt over all frames at once with a forward-difference Jacobian (6 columns).
    smooth  a sequence-level pass: the root pose and the finger joints through a short centred window.

Frames without a valid hand hold the nearest valid frame's solution and are flagged invalid.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from egoaero.contact.window import smooth_on_segments
from egoaero.demo.smoothing import smooth_poses
from egoaero.geometry.se3 import inverse
from egoaero.robot.config import RetargetConfig
from egoaero.robot.hand import FINGERTIP_HUMAN, PALM_HUMAN, RobotHandSpec, palm_frames
from egoaero.timeline import hold_nearest

_FD_STEP = 1e-5  # radians, forward-difference step of the finger Jacobian


@dataclass(frozen=True)
class Retargeted:
    """The robot reference trajectory (T frames, table frame, metres, radians).

    Attributes:
        qpos: (T,D) driven joints in the URDF's order (joint_names): root (relative to root_frame), wrist (0),
            fingers.
        root_frame: (4,4) where the articulation is mounted, table frame: the clip's mean root pose.
        joint_names: the D driven joint names.
        base_poses: (T,4,4) the robot base link (palm) pose, table frame.
        robot_tips / human_tips: (T,5,3) fingertips thumb..little.
        robot_keypoints / human_keypoints: (T,K,3) tips then intermediate keypoints, corresponding row by row.
        valid: (T,) bool frames with a human hand; in_range: (T,5) bool per finger thumb..little: valid frames
            where none of the finger's joints is held at a limit the human pose pushes past (the human finger's
            pose is within the robot's range).
        seconds: solver wall time.
    """

    qpos: np.ndarray
    root_frame: np.ndarray
    joint_names: tuple[str, ...]
    base_poses: np.ndarray
    robot_tips: np.ndarray
    human_tips: np.ndarray
    robot_keypoints: np.ndarray
    human_keypoints: np.ndarray
    valid: np.ndarray
    in_range: np.ndarray
    seconds: float

    def tip_errors(self) -> np.ndarray:
        """(T,5) fingertip distances robot-human, metres (NaN on invalid frames)."""
        e = np.linalg.norm(self.robot_tips - self.human_tips, axis=-1)
        return np.where(self.valid[:, None], e, np.nan)


def hand_offset(spec: RobotHandSpec) -> tuple[np.ndarray, np.ndarray]:
    """(palm_to_base (4,4), root_to_base (4,4)) of the robot at rest: its base link in its own palm frame, and in
    the floating root's frame (root and wrist joints at 0; neither depends on the finger joints)."""
    tree = spec.tree
    rest = tree.forward(np.zeros((1, len(tree.driven))), list(spec.palm_links) + [spec.base_link])[0]
    palm = palm_frames(rest[None, 0, :3, 3], rest[None, 1:5, :3, 3])[0]
    return inverse(palm) @ rest[5], rest[5]


def root_joint_values(root_poses: np.ndarray) -> np.ndarray:
    """(T,6) floating-root joints (x, y, z, then intrinsic X-Y-Z Euler angles, unwrapped over time) of root poses
    (T,4,4)."""
    angles = Rotation.from_matrix(root_poses[:, :3, :3]).as_euler("XYZ")
    return np.concatenate([root_poses[:, :3, 3], np.unwrap(angles, axis=0)], axis=1)


def mean_root_frame(root_poses: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(4,4) the mean (chordal L2) rotation and mean position of root poses (T,4,4) over the valid frames (T,)."""
    frame = np.eye(4)
    frame[:3, :3] = Rotation.from_matrix(root_poses[valid, :3, :3]).mean().as_matrix()
    frame[:3, 3] = root_poses[valid, :3, 3].mean(axis=0)
    return frame


def retarget(human_joints: np.ndarray, valid: np.ndarray, spec: RobotHandSpec, cfg: RetargetConfig) -> Retargeted:
    """Retarget a human hand trajectory to the robot hand.

    Args:
        human_joints: (T,21,3) MANO-order joints, table frame, metres (NaN rows allowed where not valid).
        valid: (T,) bool frames with a hand.
        spec: the robot hand. cfg: solver settings.
    """
    t0 = time.perf_counter()
    joints = np.asarray(human_joints, float)
    T = len(joints)
    valid = np.asarray(valid, bool) & np.isfinite(joints.reshape(T, -1)).all(axis=1)
    if not valid.any():
        raise ValueError("retarget: no frame has a valid hand")
    tree = spec.tree
    names = tuple(tree.driven)
    root_idx = [names.index(n) for n in spec.root_joints]
    finger_idx = np.array([names.index(n) for n in spec.finger_joints])
    filled = hold_nearest(joints, valid)

    # Wrist: the robot palm frame on the human palm frame, then the root that puts the base link there.
    palm_to_base, root_to_base = hand_offset(spec)
    human_palm = palm_frames(filled[:, PALM_HUMAN[0]], filled[:, list(PALM_HUMAN[1:])])
    human_palm = smooth_poses(human_palm, np.ones(T, bool), cfg.smoothing_window)

    human_ids = list(FINGERTIP_HUMAN) + list(spec.keypoint_human)
    links = list(spec.tip_links) + list(spec.keypoint_links)
    target = filled[:, human_ids]  # (T,K,3)
    w = np.sqrt(np.array([cfg.tip_weight] * len(spec.tip_links) + [cfg.keypoint_weight] * len(spec.keypoint_links)))
    lower, upper = tree.lower[finger_idx], tree.upper[finger_idx]
    q = np.zeros((T, len(names)))
    q[:, finger_idx] = np.clip(0.5 * (lower + upper), lower, upper)
    D = len(finger_idx)
    lam = cfg.temporal_weight

    def residual(qq: np.ndarray) -> np.ndarray:
        """(N,3K) weighted residuals of configurations qq (N,D); N a multiple of T (copies of the frames)."""
        p = (tree.forward(qq, links)[:, :, :3, 3] @ Rm.T + tm).reshape(-1, T, len(links), 3)
        return ((p - target) * w[None, None, :, None]).reshape(len(qq), -1)

    def jacobian(r: np.ndarray) -> np.ndarray:
        """(T,3K,D) forward differences of the residuals r (T,3K) at q: one forward pass for all D copies."""
        qq = np.repeat(q[None], D, axis=0)
        qq[np.arange(D), :, finger_idx] += _FD_STEP
        return ((residual(qq.reshape(D * T, -1)).reshape(D, T, -1) - r[None]) / _FD_STEP).transpose(1, 2, 0)

    base_poses = human_palm @ palm_to_base
    root_poses = base_poses @ inverse(root_to_base)
    root_frame = mean_root_frame(root_poses, valid)
    Rm, tm = root_frame[:3, :3], root_frame[:3, 3]
    q[:, root_idx] = root_joint_values(inverse(root_frame) @ root_poses)
    rows = np.arange(T)[:, None]
    n_nb = np.full(T, 2.0)  # temporal neighbours of each frame
    n_nb[[0, -1]] -= 1
    for _ in range(cfg.iterations):
        r = residual(q)
        J = jacobian(r)
        qf = q[:, finger_idx]
        prev, nxt = np.vstack([qf[:1], qf[:-1]]), np.vstack([qf[1:], qf[-1:]])
        grad = np.einsum("tkd,tk->td", J, r) + lam * (n_nb[:, None] * qf - np.where(rows > 0, prev, 0)
                                                      - np.where(rows < T - 1, nxt, 0))
        H = np.einsum("tkd,tke->tde", J, J) + (cfg.damping + lam * n_nb)[:, None, None] * np.eye(D)
        q[:, finger_idx] = np.clip(qf - np.linalg.solve(H, grad[..., None])[..., 0], lower, upper)

    # In range: no joint at a limit that the fit pushes past (a last gradient, at the solution).
    r = residual(q)
    g = np.einsum("tkd,tk->td", jacobian(r), r)
    qf = q[:, finger_idx]
    tol = cfg.limit_tolerance
    # Pushed past: at the lower limit with the descent direction (-g) negative, or at the upper one with it positive.
    past = ((qf <= lower + tol) & (g > 1e-6)) | ((qf >= upper - tol) & (g < -1e-6))  # (T,D)
    in_range = valid[:, None] & ~(past.astype(float) @ spec.joint_finger_matrix() > 0)  # (T,5)

    if cfg.smoothing_window > 1:
        q[:, finger_idx] = smooth_on_segments(q[:, finger_idx], np.ones(T, bool), cfg.smoothing_window, np.ones(T))
    robot = tree.forward(q, links)[:, :, :3, 3] @ Rm.T + tm
    return Retargeted(qpos=q, root_frame=root_frame, joint_names=names, base_poses=base_poses, robot_tips=robot[:, :5],
                      human_tips=filled[:, list(FINGERTIP_HUMAN)], robot_keypoints=robot, human_keypoints=target,
                      valid=valid, in_range=in_range, seconds=time.perf_counter() - t0)
