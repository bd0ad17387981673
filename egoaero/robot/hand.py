"""The robot hands retargeting knows: URDF, driven finger joints and the robot-to-human keypoint correspondence.

The Inspire RH56DFX hand ships with mani-skill (its floating variant is ManiSkill's `floating_inspire_hand_*`
agent): 6 root joints (xyz prismatic, then xyz revolute), wrist pitch and yaw, and 6 driven finger joints (thumb
CMC yaw and pitch, one MCP per finger) with 6 mimic joints. The keypoints are link origins (joint axes) and the
fingertip links; human keypoints are MANO-order joints (egoaero.hand.skeleton).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from egoaero.robot.kinematics import KinematicTree

FINGERTIP_HUMAN = (4, 8, 12, 16, 20)
# The palm frame is built from the wrist and the four finger bases, the same way on both hands.
PALM_HUMAN = (0, 5, 9, 13, 17)  # wrist, index/middle/ring/little MCP


@dataclass(frozen=True)
class RobotHandSpec:
    """A floating robot hand for retargeting.

    Attributes:
        name: the spec's id (conf robot.hand).
        urdf: path of the floating-base URDF.
        agent_uid: the ManiSkill agent that loads the same URDF.
        root_joints: the 6 floating-base joints (x, y, z prismatic; x, y, z revolute, applied in that order).
        wrist_joints: joints between the floating base and the palm, held at 0 (the root carries the wrist pose).
        finger_joints: the driven finger joints retargeting solves for.
        palm_links: robot links of PALM_HUMAN (wrist, then the four finger bases).
        tip_links: fingertip links, thumb..little (FINGERTIP_HUMAN).
        keypoint_links: intermediate keypoint links; keypoint_human: their MANO joints.
        distal_links: the links carrying each fingertip's collision shape, thumb..little (contact forces).
        proximal_links: the links before them (grasp clearance exempts both on a pressing finger).
        base_link: the palm link whose pose retargeting places (the hand-to-robot base offset's target).
    """

    name: str
    urdf: Path
    agent_uid: str
    root_joints: tuple[str, ...]
    wrist_joints: tuple[str, ...]
    finger_joints: tuple[str, ...]
    palm_links: tuple[str, ...]
    tip_links: tuple[str, ...]
    keypoint_links: tuple[str, ...]
    keypoint_human: tuple[int, ...]
    base_link: str
    distal_links: tuple[str, ...] = ()
    proximal_links: tuple[str, ...] = ()  # the link before each distal link, thumb..little

    finger_of_joint: tuple[int, ...] = ()  # the finger (0..4 thumb..little) each finger joint moves

    @property
    def tree(self) -> KinematicTree:
        return _tree(self.urdf)

    def joint_finger_matrix(self) -> np.ndarray:
        """(D,5) 0/1: finger joint d moves finger f."""
        m = np.zeros((len(self.finger_joints), 5))
        m[np.arange(len(self.finger_joints)), list(self.finger_of_joint)] = 1.0
        return m


@lru_cache(maxsize=4)
def _tree(urdf: Path) -> KinematicTree:
    return KinematicTree.from_file(urdf)


def _inspire(side: str) -> RobotHandSpec:
    from mani_skill import PACKAGE_ASSET_DIR

    p = f"{side}_hand_"
    return RobotHandSpec(
        name=f"inspire_{side}",
        urdf=Path(PACKAGE_ASSET_DIR) / f"robots/inspire_hand/RH56DFX-2LR/urdf/inspire_hand_{side}_floating.urdf",
        agent_uid=f"floating_inspire_hand_{side}",
        root_joints=tuple(f"root_{a}_axis_joint" for a in "xyz") + tuple(f"root_{a}_rot_joint" for a in "xyz"),
        wrist_joints=(f"{p}wrist_pitch_joint", f"{p}wrist_yaw_joint"),
        finger_joints=(f"{p}thumb_CMC_yaw_joint", f"{p}thumb_CMC_pitch_joint", f"{p}index_MCP_joint",
                       f"{p}middle_MCP_joint", f"{p}ring_MCP_joint", f"{p}pinky_MCP_joint"),
        palm_links=(f"{p}hand_base_link",) + tuple(f"{p}{f}_proximal" for f in ("index", "middle", "ring", "pinky")),
        tip_links=tuple(f"{p}{f}_tip" for f in ("thumb", "index", "middle", "ring", "pinky")),
        # thumb MCP and IP, then each finger's PIP (FACTS: tips alone retarget the Inspire hand poorly)
        keypoint_links=(f"{p}thumb_proximal", f"{p}thumb_distal") + tuple(
            f"{p}{f}_middle" for f in ("index", "middle", "ring", "pinky")),
        keypoint_human=(2, 3, 6, 10, 14, 18),
        base_link=f"{p}hand_base_link",
        finger_of_joint=(0, 0, 1, 2, 3, 4),
        distal_links=(f"{p}thumb_distal",) + tuple(f"{p}{f}_middle" for f in ("index", "middle", "ring", "pinky")),
        proximal_links=(f"{p}thumb_proximal",) + tuple(f"{p}{f}_proximal"
                                                        for f in ("index", "middle", "ring", "pinky")),
    )


ROBOT_HANDS = ("inspire_right", "inspire_left")


def robot_hand(name: str) -> RobotHandSpec:
    """The spec named by conf robot.hand (`inspire_right` | `inspire_left`)."""
    if name not in ROBOT_HANDS:
        raise ValueError(f"robot.hand must be one of {', '.join(ROBOT_HANDS)}, got '{name}'")
    return _inspire(name.split("_", 1)[1])


def palm_frames(wrist: np.ndarray, bases: np.ndarray) -> np.ndarray:
    """(N,4,4) palm frames from wrist (N,3) and the four finger bases (N,4,3) index..little, any common frame.

    Origin: the mean of the finger bases; x: from the wrist toward that mean (along the fingers); y: toward the
    index base, orthogonal to x; z = x cross y (the palm normal; its side depends on the handedness, the same for
    a right human hand and a right robot hand).
    """
    origin = bases.mean(axis=1)
    x = origin - wrist
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    lateral = bases[:, 0] - bases[:, 3]
    y = lateral - np.einsum("ni,ni->n", lateral, x)[:, None] * x
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    out = np.tile(np.eye(4), (len(wrist), 1, 1))
    out[:, :3, 0], out[:, :3, 1], out[:, :3, 2], out[:, :3, 3] = x, y, np.cross(x, y), origin
    return out
