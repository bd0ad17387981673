"""Joint and region vocabulary shared by every hand model (open hand and MANO).

Keypoint order (21, "MANO order" as hand estimators, MediaPipe and dex-retargeting use it):
    0 wrist; thumb 1 CMC, 2 MCP, 3 IP, 4 tip; index 5 MCP, 6 PIP, 7 DIP, 8 tip;
    middle 9-12; ring 13-16; little 17-20.

Bone order (16, MANO's kinematic order): 0 root (palm), index 1-3, middle 4-6, little 7-9, ring 10-12,
thumb 13-15. Each finger bone starts at a joint and ends at the next one (or the tip).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
NUM_KEYPOINTS = 21
NUM_BONES = 16

# Keypoint indices of each finger's chain, base to tip (thumb starts at the CMC).
FINGER_KEYPOINTS: dict[str, tuple[int, int, int, int]] = {
    "thumb": (1, 2, 3, 4),
    "index": (5, 6, 7, 8),
    "middle": (9, 10, 11, 12),
    "ring": (13, 14, 15, 16),
    "little": (17, 18, 19, 20),
}
FINGERTIP_KEYPOINTS: tuple[int, ...] = (4, 8, 12, 16, 20)

# Bones (MANO kinematic order) of each finger, proximal to distal.
FINGER_BONES: dict[str, tuple[int, int, int]] = {
    "index": (1, 2, 3),
    "middle": (4, 5, 6),
    "little": (7, 8, 9),
    "ring": (10, 11, 12),
    "thumb": (13, 14, 15),
}
BONE_PARENTS: np.ndarray = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14])


class Region(IntEnum):
    """Per-vertex contact-region labels (the paper's contact regions plus the rest of the hand)."""

    PALM = 0
    THENAR = 1  # the thumb-index web and thenar eminence ("hukou" in the paper)
    THUMB_PULP = 2
    INDEX_PAD = 3
    MIDDLE_PAD = 4
    RING_PAD = 5
    LITTLE_PAD = 6
    FINGER = 7  # finger surface outside the pads (dorsal side, proximal segments)


FINGER_PAD_REGION: dict[str, Region] = {
    "thumb": Region.THUMB_PULP,
    "index": Region.INDEX_PAD,
    "middle": Region.MIDDLE_PAD,
    "ring": Region.RING_PAD,
    "little": Region.LITTLE_PAD,
}


def bone_keypoints() -> dict[int, tuple[int, int]]:
    """(head, tail) keypoint index of each finger bone: the bone spans keypoint head -> tail."""
    out: dict[int, tuple[int, int]] = {}
    for finger, bones in FINGER_BONES.items():
        kps = FINGER_KEYPOINTS[finger]
        for k, bone in enumerate(bones):
            out[bone] = (kps[k], kps[k + 1])
    return out
