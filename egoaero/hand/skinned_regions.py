"""Contact regions of any skinned hand mesh (MANO included) from its rest vertices, skinning and 21 joints.

egoaero.hand.regions.label_regions needs bone frames (x along the bone, z dorsal); a model like MANO has no
such frames, so they are built here from the rest joints: x from each bone's head to its tail keypoint, z the
back of the hand (or, for the thumb, the open hand's thumb-nail direction expressed in the hand frame).
"""

from __future__ import annotations

import numpy as np

from egoaero.hand.depth_correction import vertex_normals
from egoaero.hand.regions import HandRegions, label_regions
from egoaero.hand.skeleton import FINGER_BONES, FINGER_KEYPOINTS, NUM_BONES, bone_keypoints

# The open hand's thumb-nail direction in its hand frame (egoaero.hand.model._THUMB_NAIL_HINT).
_THUMB_NAIL = np.array([-0.15, 0.55, 0.82])


def _frame(x: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    x = x / np.linalg.norm(x)
    z = z_hint - (z_hint @ x) * x
    z /= np.linalg.norm(z)
    return np.stack([x, np.cross(z, x), z], axis=1)


def hand_frame(joints: np.ndarray, is_rhand: bool = True) -> np.ndarray:
    """(3,3) columns x (wrist to middle MCP), y = z cross x, z (back of the hand) from joints (21,3); y points
    toward the thumb on a right hand, away from it on a left hand (the frame is right-handed either way)."""
    kp = FINGER_KEYPOINTS
    x = joints[kp["middle"][0]] - joints[0]
    across = joints[kp["index"][0]] - joints[kp["little"][0]]  # toward the thumb side on either hand
    z = np.cross(x, across) * (1.0 if is_rhand else -1.0)
    return _frame(x, z)


def regions_from_skinning(rest_vertices: np.ndarray, faces: np.ndarray, vertex_bone: np.ndarray,
                          rest_joints: np.ndarray, is_rhand: bool = True) -> HandRegions:
    """Region labels, fingers and finger-chain weights of a skinned hand in its rest pose.

    rest_vertices: (V,3) metres, any frame; faces: (F,3) wound outward; vertex_bone: (V,) dominant bone (MANO
    kinematic order, e.g. the argmax of the skinning weights); rest_joints: (21,3) MANO keypoint order.
    """
    # Label in the open hand's right-hand frame (wrist at the origin, palm toward -z): label_regions' palmar
    # test is written in that frame. A left hand is mirrored across y into a right hand first.
    H = hand_frame(rest_joints, is_rhand)
    mirror = np.array([1.0, 1.0 if is_rhand else -1.0, 1.0])
    verts = (rest_vertices - rest_joints[0]) @ H * mirror
    joints = (rest_joints - rest_joints[0]) @ H * mirror
    faces = faces if is_rhand else faces[:, ::-1]
    heads = np.zeros((NUM_BONES, 3))
    rots = np.tile(np.eye(3), (NUM_BONES, 1, 1))
    lengths = np.zeros(NUM_BONES)
    thumb = set(FINGER_BONES["thumb"])
    for bone, (head, tail) in bone_keypoints().items():
        axis = joints[tail] - joints[head]
        heads[bone], lengths[bone] = joints[head], np.linalg.norm(axis)
        rots[bone] = _frame(axis, _THUMB_NAIL if bone in thumb else np.array([0.0, 0.0, 1.0]))
    return label_regions(rest_vertices=verts, rest_normals=vertex_normals(verts, faces), vertex_bone=vertex_bone,
                         rest_heads=heads, rest_rotations=rots, bone_lengths=lengths, rest_joints=joints)
