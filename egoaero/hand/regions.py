"""Contact regions and finger-chain weights, derived from any skinned hand (open hand or MANO).

The same rule labels both models, so contact optimization sees the same regions whichever model produced the
vertices: pads are the palmar-facing distal half of each distal segment; the thenar region is the palmar skin
around the thumb-index web; finger-chain weights grow with arc length along the finger (0 at its base on the
palm, 1 at the tip), as the paper's alpha_i^f ("vertices closer to the distal fingertip receive larger weights,
palm and wrist ~0").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.hand.skeleton import FINGER_BONES, FINGER_KEYPOINTS, FINGER_PAD_REGION, FINGERS, Region

# Palmar-facing threshold: cosine between a vertex normal and the bone's palmar direction (-z of the bone frame).
_PAD_COS = 0.3
# Pads cover the distal part of the distal segment (fraction of its length measured from its head).
_PAD_START = 0.3
_THENAR_RADIUS = 0.026  # metres around the thumb-index web point, scaled with the hand


@dataclass(frozen=True)
class HandRegions:
    """Per-vertex labels of a hand mesh.

    label: (V,) int, a `Region` value per vertex.
    finger: (V,) int, 0..4 = thumb..little for finger vertices, -1 for palm vertices.
    chain_weight: (V,) float in [0,1], the finger-chain weight alpha_i^f (0 on the palm).
    """

    label: np.ndarray
    finger: np.ndarray
    chain_weight: np.ndarray

    def vertices_of(self, region: Region) -> np.ndarray:
        """Indices of the vertices with this label."""
        return np.flatnonzero(self.label == int(region))

    def pad_vertices(self, finger: str) -> np.ndarray:
        """Indices of the fingertip pad (thumb: pulp) vertices of a finger."""
        return self.vertices_of(FINGER_PAD_REGION[finger])


def label_regions(
    rest_vertices: np.ndarray,
    rest_normals: np.ndarray,
    vertex_bone: np.ndarray,
    rest_heads: np.ndarray,
    rest_rotations: np.ndarray,
    bone_lengths: np.ndarray,
    rest_joints: np.ndarray,
) -> HandRegions:
    """Label a skinned hand in its rest pose.

    rest_vertices, rest_normals: (V,3) hand frame (metres; unit normals).
    vertex_bone: (V,) dominant bone of each vertex (MANO kinematic order; 0 = palm/root).
    rest_heads: (16,3) bone heads, rest_rotations: (16,3,3) bone frames (x along the bone, z dorsal),
    bone_lengths: (16,), rest_joints: (21,3) keypoints in MANO order — all hand frame, metres.
    """
    n = len(rest_vertices)
    label = np.full(n, int(Region.PALM))
    finger_of = np.full(n, -1)
    chain = np.zeros(n)
    # Position of each vertex along its bone axis, in the bone frame.
    local = np.einsum("vji,vj->vi", rest_rotations[vertex_bone], rest_vertices - rest_heads[vertex_bone])
    for f_idx, finger in enumerate(FINGERS):
        bones = FINGER_BONES[finger]
        total = float(sum(bone_lengths[b] for b in bones))
        before = 0.0
        for k, bone in enumerate(bones):
            sel = vertex_bone == bone
            finger_of[sel] = f_idx
            label[sel] = int(Region.FINGER)
            along = np.clip(local[sel, 0], 0.0, bone_lengths[bone])
            chain[sel] = (before + along) / total
            before += bone_lengths[bone]
            if k == 2:
                palmar = -rest_rotations[bone][:, 2]
                facing = rest_normals[sel] @ palmar > _PAD_COS
                distal = local[sel, 0] > _PAD_START * bone_lengths[bone]
                idx = np.flatnonzero(sel)[facing & distal]
                label[idx] = int(FINGER_PAD_REGION[finger])
    # Thenar / thumb-index web: palmar skin of the palm and thumb metacarpal near the web point.
    kp = FINGER_KEYPOINTS
    web = 0.5 * (rest_joints[kp["thumb"][1]] + rest_joints[kp["index"][0]])
    hand_scale = np.linalg.norm(rest_joints[kp["middle"][0]] - rest_joints[0]) / 0.097
    near = np.linalg.norm(rest_vertices - web, axis=1) < _THENAR_RADIUS * hand_scale
    palmar_side = rest_normals[:, 2] < 0.2  # hand frame: the palm faces -z
    on_base = (vertex_bone == 0) | (vertex_bone == FINGER_BONES["thumb"][0])
    label[near & palmar_side & on_base] = int(Region.THENAR)
    return HandRegions(label=label, finger=finger_of, chain_weight=chain)
