"""The simulation task of one demo (stage build_task): what an environment needs to replay and score it.

A task directory (format `egoaero-task/1`), table frame (z up, the table top at z = 0), metres, radians:

    task.json          header: fps, frames, robot hand (agent uid, URDF, driven joints), object physical
                       properties (mass from the mesh volume and conf density, frictions), the collision parts and
                       their coacd parameters, contact windows, the robot-to-human keypoint correspondence
    object_visual.obj  the reconstructed object mesh (object frame)
    collision/part_*.obj  its convex decomposition (object frame)
    reference.npz      per frame (see TASK_REFERENCE_KEYS): object_poses (T,4,4) object-to-table, object_valid (T,),
                       wrist_poses (T,4,4) the human palm frame, human_tips (T,5,3), human_keypoints (T,K,3) (rows
                       correspond to robot_keypoint_links), hand_valid (T,), robot_qpos (T,D) the retargeted
                       initialization (URDF order), robot_base_poses (T,4,4), contact_window (T,) bool (the
                       contact stage's active window), grasp (T,) bool, finger_contact (T,5) bool (gap after the
                       contact optimization below the contact tolerance)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.robot.hand import FINGERTIP_HUMAN, PALM_HUMAN, RobotHandSpec, palm_frames
from egoaero.timeline import clean_runs, runs

TASK_FORMAT = "egoaero-task/1"
TASK_REFERENCE_KEYS = ("object_poses", "object_valid", "wrist_poses", "human_tips", "human_keypoints", "hand_valid",
                       "robot_qpos", "robot_base_poses", "contact_window", "grasp", "finger_contact")


@dataclass(frozen=True)
class ObjectPhysics:
    """Defaults for the reconstructed object's simulation body (conf robot.object)."""

    density: float = 400.0          # kg/m^3: everyday hand-held objects are often hollow; water is 1000
    static_friction: float = 1.0
    dynamic_friction: float = 0.8
    restitution: float = 0.0
    min_mass: float = 0.02          # kg, a floor for thin or badly closed reconstructions

    def __post_init__(self) -> None:
        if not self.density > 0 or not self.min_mass > 0:
            raise ValueError("robot.object.density and min_mass must be > 0")
        if self.static_friction < 0 or self.dynamic_friction < 0 or not 0 <= self.restitution <= 1:
            raise ValueError("robot.object frictions must be >= 0 and restitution in [0, 1]")

    def mass(self, volume_m3: float) -> float:
        return max(self.density * abs(float(volume_m3)), self.min_mass)


def frame_windows(mask: np.ndarray) -> list[list[int]]:
    """[[start, stop), ...] runs of a (T,) bool mask, as JSON-ready lists."""
    return [[int(a), int(b)] for a, b in runs(np.asarray(mask, bool))]


def finger_contact(gaps_after: np.ndarray, hand_valid: np.ndarray, contact_tolerance: float, contact_bridge: int = 0,
                   min_contact_frames: int = 1) -> np.ndarray:
    """(T,5) bool fingers thumb..little in contact: the gap after contact optimization (T,5) metres (NaN without a
    pose) below contact_tolerance on valid hand frames (T,), each finger's runs cleaned (gaps of contact_bridge
    frames bridged, runs shorter than min_contact_frames dropped): the per-frame gap flickers around the tolerance,
    and the stage II reward, the penetration check and the grasp targets would switch a finger on and off."""
    with np.errstate(invalid="ignore"):
        touching = np.asarray(gaps_after, float) < contact_tolerance
    return np.stack([clean_runs(touching[:, f], contact_bridge, min_contact_frames)
                     for f in range(touching.shape[1])], axis=1) & np.asarray(hand_valid, bool)[:, None]


def task_reference(hand_joints: np.ndarray, hand_valid: np.ndarray, object_poses: np.ndarray,
                   object_valid: np.ndarray, robot_qpos: np.ndarray, robot_base_poses: np.ndarray,
                   contact_window: np.ndarray, grasp: np.ndarray, gaps_after: np.ndarray, contact_tolerance: float,
                   spec: RobotHandSpec, contact_bridge: int = 0, min_contact_frames: int = 1
                   ) -> dict[str, np.ndarray]:
    """The reference arrays of a task (TASK_REFERENCE_KEYS), table frame.

    Args:
        hand_joints: (T,21,3) the contact-optimized human joints, MANO order. hand_valid: (T,) bool.
        object_poses: (T,4,4) object-to-table; object_valid: (T,) bool.
        robot_qpos: (T,D) retargeted driven joints; robot_base_poses: (T,4,4).
        contact_window, grasp: (T,) bool from the contact report. gaps_after: (T,5) metres (NaN without a pose).
        contact_tolerance: metres. contact_bridge, min_contact_frames: frames (finger_contact).
    """
    joints = np.asarray(hand_joints, float)
    T = len(joints)
    ok = np.asarray(hand_valid, bool) & np.isfinite(joints.reshape(T, -1)).all(axis=1)
    wrist = np.full((T, 4, 4), np.nan)
    if ok.any():
        wrist[ok] = palm_frames(joints[ok, PALM_HUMAN[0]], joints[ok][:, list(PALM_HUMAN[1:])])
    ids = list(FINGERTIP_HUMAN) + list(spec.keypoint_human)
    return {
        "object_poses": np.asarray(object_poses, float), "object_valid": np.asarray(object_valid, bool),
        "wrist_poses": wrist, "human_tips": joints[:, list(FINGERTIP_HUMAN)], "human_keypoints": joints[:, ids],
        "hand_valid": ok, "robot_qpos": np.asarray(robot_qpos, float),
        "robot_base_poses": np.asarray(robot_base_poses, float),
        "contact_window": np.asarray(contact_window, bool), "grasp": np.asarray(grasp, bool),
        "finger_contact": finger_contact(gaps_after, ok, contact_tolerance, contact_bridge, min_contact_frames),
    }
