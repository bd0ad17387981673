"""Human hand (MANO-order joints, table frame) to a floating robot hand: the reference trajectory the task follows.

    wrist   the robot's palm frame (egoaero.robot.hand.palm_frames, built from its wrist and finger-base links)
            is placed on the human's palm frame: base pose H_t = P_t^human  inv(P^robot) H^robot, a fixed,
            documented hand-to-robot offset (the robot's base link as seen from its own palm frame). The floating
            root carries the whole pose (wrist pitch/yaw held at 0), as root xyz and intrinsic XYZ Euler angles,
            unwrapped over time (a jump of pi in a root target blows up the simulation), relative to a root frame
            (the articulation's mount) at the clip's mean root pose: the Euler chain then stays near 0, far from
            its gimbal lock (middle angle at +-90 deg), where the PD-driven root joints spin up and explode.
            That palm-aligned root r0_t is the wrist's anchor, not a constraint: the Inspire hand's thumb sits
            elsewhere on its palm than a human's, and a grasp is only reachable if the wrist may move a little.
    joints  position retargeting: per frame, the finger joints and the root joints q_t minimise
                sum_k w_k ||p_k(q_t) - x_k,t||^2 + ||r_t - r0_t||^2_W + lambda_t ||q_t - q_{t-1}||^2 (Jacobi)
            over the fingertips and intermediate keypoints (thumb MCP/IP, finger PIPs), in the table frame and
            unscaled (the robot has to touch where the human touched), inside the finger joints' limits, W the
            wrist anchor's weights (position per m^2, rotation per rad^2): projected Levenberg-Marquardt over all
            frames at once with the kinematic tree's analytic Jacobian (12 columns).
            With grasp targets (egoaero.robot.grasp), the fingertips of fingers in contact aim at the object's
            surface pressed in by a squeeze depth, weighted up: a PD-driven fingertip that stops on the surface
            short of its target is what presses, and a target on the surface presses with nothing; and points
            on the other links' convex hulls keep a clearance outside the object (_Clearance).
    smooth  a sequence-level pass: the root pose and the joints through a short centred window.

Frames without a valid hand hold the nearest valid frame's solution and are flagged invalid.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from egoaero.contact.gaps import batched_signed_distances
from egoaero.contact.window import smooth_on_segments
from egoaero.demo.smoothing import smooth_poses
from egoaero.geometry.se3 import inverse
from egoaero.robot.config import RetargetConfig
from egoaero.robot.grasp import GraspTargets, link_surface_points
from egoaero.robot.hand import FINGERTIP_HUMAN, PALM_HUMAN, RobotHandSpec, palm_frames
from egoaero.timeline import hold_nearest

_CLEARANCE_REACH = 0.01  # metres beyond the clearance where the hull points' distances are resolved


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


def retarget(human_joints: np.ndarray, valid: np.ndarray, spec: RobotHandSpec, cfg: RetargetConfig,
             grasp: GraspTargets | None = None) -> Retargeted:
    """Retarget a human hand trajectory to the robot hand.

    Args:
        human_joints: (T,21,3) MANO-order joints, table frame, metres (NaN rows allowed where not valid).
        valid: (T,) bool frames with a hand.
        spec: the robot hand. cfg: solver settings.
        grasp: optional fingertip targets of the fingers in contact (their weight cfg.contact_weight); the
            reported errors stay against the human hand.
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
    opt_idx = np.array(root_idx + finger_idx.tolist())  # the solved columns: root (6) then fingers
    filled = hold_nearest(joints, valid)

    # Wrist: the robot palm frame on the human palm frame, then the root that puts the base link there.
    palm_to_base, root_to_base = hand_offset(spec)
    human_palm = palm_frames(filled[:, PALM_HUMAN[0]], filled[:, list(PALM_HUMAN[1:])])
    human_palm = smooth_poses(human_palm, np.ones(T, bool), cfg.smoothing_window)

    human_ids = list(FINGERTIP_HUMAN) + list(spec.keypoint_human)
    links = list(spec.tip_links) + list(spec.keypoint_links)
    target = filled[:, human_ids]  # (T,K,3)
    w = np.sqrt(np.array([cfg.tip_weight] * len(spec.tip_links) + [cfg.keypoint_weight] * len(spec.keypoint_links)))
    w = np.tile(w, (T, 1))  # (T,K)
    aim = target.copy()
    if grasp is not None:
        press = np.asarray(grasp.contact, bool) & valid[:, None]
        aim[:, :5] = np.where(press[..., None], grasp.tips, aim[:, :5])
        w[:, :5] *= np.where(press, np.sqrt(cfg.contact_weight), 1.0)
    lower, upper = tree.lower[opt_idx], tree.upper[opt_idx]
    lower[:6], upper[:6] = -np.inf, np.inf  # the floating root is unbounded
    q = np.zeros((T, len(names)))
    q[:, finger_idx] = np.clip(0.5 * (tree.lower[finger_idx] + tree.upper[finger_idx]), tree.lower[finger_idx],
                               tree.upper[finger_idx])
    D = len(opt_idx)
    lam = cfg.temporal_weight
    anchor_w = np.array([cfg.wrist_position_weight] * 3 + [cfg.wrist_rotation_weight] * 3 + [0.0] * len(finger_idx))

    clearance = _Clearance(spec, grasp, cfg) if grasp is not None and grasp.surface is not None \
        and cfg.clearance_weight > 0 else None
    K = len(links)
    point_links = links + (list(clearance.links) if clearance is not None else [])
    point_local = np.zeros((K, 3)) if clearance is None else np.vstack([np.zeros((K, 3)), clearance.points])
    point_rows = np.arange(K) if clearance is None else np.concatenate([np.arange(K), K + clearance.row])

    def linearised(qq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals r (T,R) at configurations qq (T,D) and their Jacobian (T,R,D) over the solved columns: the
        keypoints (3K rows), then with grasp targets the hull clearances."""
        x, Jx = tree.point_jacobian(qq, point_links, point_local, point_rows)  # mount frame
        x = x @ Rm.T + tm
        Jx = Rm @ Jx[..., opt_idx]  # table frame
        r = ((x[:, :K] - aim) * w[..., None]).reshape(T, -1)
        J = (Jx[:, :K] * w[..., None, None]).reshape(T, 3 * K, D)
        if clearance is None:
            return r, J
        rc, Jc = clearance.rows(x[:, K:], Jx[:, K:])
        return np.concatenate([r, rc], axis=1), np.concatenate([J, Jc], axis=1)

    base_poses = human_palm @ palm_to_base
    root_poses = base_poses @ inverse(root_to_base)
    root_frame = mean_root_frame(root_poses, valid)
    Rm, tm = root_frame[:3, :3], root_frame[:3, 3]
    q[:, root_idx] = root_joint_values(inverse(root_frame) @ root_poses)
    anchor = q[:, opt_idx].copy()
    rows = np.arange(T)[:, None]
    n_nb = np.full(T, 2.0)  # temporal neighbours of each frame
    n_nb[[0, -1]] -= 1
    for _ in range(cfg.iterations):
        r, J = linearised(q)
        qf = q[:, opt_idx]
        prev, nxt = np.vstack([qf[:1], qf[:-1]]), np.vstack([qf[1:], qf[-1:]])
        grad = (np.einsum("tkd,tk->td", J, r) + anchor_w * (qf - anchor)
                + lam * (n_nb[:, None] * qf - np.where(rows > 0, prev, 0) - np.where(rows < T - 1, nxt, 0)))
        H = (np.einsum("tkd,tke->tde", J, J) + np.eye(D) * anchor_w
             + (cfg.damping + lam * n_nb)[:, None, None] * np.eye(D))
        q[:, opt_idx] = np.clip(qf - np.linalg.solve(H, grad[..., None])[..., 0], lower, upper)

    # In range: no finger joint at a limit that the fit pushes past (a last gradient, at the solution).
    r, J = linearised(q)
    g = np.einsum("tkd,tk->td", J[:, :3 * K], r[:, :3 * K])[:, 6:]
    qf = q[:, finger_idx]
    flo, fup = tree.lower[finger_idx], tree.upper[finger_idx]
    tol = cfg.limit_tolerance
    # Pushed past: at the lower limit with the descent direction (-g) negative, or at the upper one with it positive.
    past = ((qf <= flo + tol) & (g > 1e-6)) | ((qf >= fup - tol) & (g < -1e-6))  # (T,D)
    in_range = valid[:, None] & ~(past.astype(float) @ spec.joint_finger_matrix() > 0)  # (T,5)

    if cfg.smoothing_window > 1:
        q[:, opt_idx] = smooth_on_segments(q[:, opt_idx], np.ones(T, bool), cfg.smoothing_window, np.ones(T))
    fk = tree.forward(q, links + [spec.base_link])
    robot = fk[:, :-1, :3, 3] @ Rm.T + tm
    return Retargeted(qpos=q, root_frame=root_frame, joint_names=names, base_poses=root_frame @ fk[:, -1],
                      robot_tips=robot[:, :5], human_tips=filled[:, list(FINGERTIP_HUMAN)], robot_keypoints=robot,
                      human_keypoints=target, valid=valid, in_range=in_range, seconds=time.perf_counter() - t0)


class _Clearance:
    """The hand's collision surfaces kept outside the object (egoaero.robot.grasp): residual rows
    w_c max(0, c - s_t(x)) over points x on the links' convex hulls, s_t the signed distance to the object surface
    and c the clearance. Their Jacobian is the nearest sample's normal times the point's: ds = n . dx.
    The links of fingers pressing on the object are exempt (their targets are inside it, see GraspTargets: what
    presses there is grip).
    """

    def __init__(self, spec: RobotHandSpec, grasp: GraspTargets, cfg: RetargetConfig) -> None:
        self.links, self.points, self.row = link_surface_points(spec.urdf, cfg.clearance_points)
        finger = {n: f for f, n in enumerate(spec.distal_links)}
        finger.update({n: f for f, n in enumerate(spec.proximal_links)})
        of_point = np.array([finger.get(self.links[r], -1) for r in self.row])  # (P,) finger of a finger link
        exempt = (of_point >= 0)[None] & np.asarray(grasp.contact, bool)[:, np.maximum(of_point, 0)]
        self.on = ~exempt & np.asarray(grasp.object_valid, bool)[:, None]  # (T,P)
        self.poses, self.surface = grasp.object_poses, grasp.surface
        self.c, self.w = cfg.clearance, np.sqrt(cfg.clearance_weight)

    def rows(self, x: np.ndarray, Jx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (T,P) and Jacobian (T,P,D) of hull points x (T,P,3), table frame, Jacobian Jx (T,P,3,D)."""
        s, n = batched_signed_distances(x, self.poses, self.surface, self.c + _CLEARANCE_REACH, workers=1)
        hit = self.on & np.isfinite(s) & (s < self.c)
        r = np.where(hit, self.w * (self.c - np.where(hit, s, 0.0)), 0.0)
        return r, -self.w * np.einsum("tpi,tpid->tpd", n, Jx) * hit[..., None]
