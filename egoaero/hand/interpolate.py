"""Short gaps in a hand track filled by interpolation, flagged; longer gaps stay invalid.

Across a gap between valid frames a and b, the hand moves rigidly about its vertex centroid (the centroid
linearly, the rotation by slerp: a linear blend of vertices would shrink a turning hand) while its articulation
blends linearly in the hand's own frame (frame b's shape rotated back into frame a's orientation). Joints follow
the same rigid motion, so the joints stay on the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.geometry import so3
from egoaero.geometry.align import kabsch
from egoaero.timeline import gaps


@dataclass(frozen=True)
class InterpolatedTrack:
    """vertices (T,V,3), joints (T,21,3): camera frame, metres (NaN where still invalid); valid (T,) bool
    (interpolated frames included); interpolated (T,) bool, the frames filled here."""

    vertices: np.ndarray
    joints: np.ndarray
    valid: np.ndarray
    interpolated: np.ndarray


def interpolate_gaps(vertices: np.ndarray, joints: np.ndarray, valid: np.ndarray, max_gap: int) -> InterpolatedTrack:
    """Fill every gap of at most `max_gap` missing frames.

    vertices: (T,V,3), joints: (T,21,3) camera frame, metres; valid: (T,) bool. Inputs are not modified.
    """
    vertices = np.array(vertices, dtype=np.float64)
    joints = np.array(joints, dtype=np.float64)
    valid = np.array(valid, dtype=bool)
    interpolated = np.zeros(len(valid), bool)
    for a, b in gaps(valid):
        if b - a - 1 > max_gap:
            continue
        ca, cb = vertices[a].mean(axis=0), vertices[b].mean(axis=0)
        R_ab, _ = kabsch(vertices[a] - ca, vertices[b] - cb)  # V_b - c_b ~ R_ab (V_a - c_a)
        va, vb = vertices[a] - ca, (vertices[b] - cb) @ R_ab  # both in frame a's orientation
        ja, jb = joints[a] - ca, (joints[b] - cb) @ R_ab
        s = (np.arange(a + 1, b) - a) / (b - a)
        R = so3.interpolate(np.eye(3), R_ab, s)  # (n,3,3)
        c = ca + s[:, None] * (cb - ca)
        shape_v = (1 - s)[:, None, None] * va + s[:, None, None] * vb
        shape_j = (1 - s)[:, None, None] * ja + s[:, None, None] * jb
        vertices[a + 1 : b] = np.einsum("nij,nvj->nvi", R, shape_v) + c[:, None]
        joints[a + 1 : b] = np.einsum("nij,nvj->nvi", R, shape_j) + c[:, None]
        valid[a + 1 : b] = True
        interpolated[a + 1 : b] = True
    vertices[~valid] = np.nan
    joints[~valid] = np.nan
    return InterpolatedTrack(vertices=vertices, joints=joints, valid=valid, interpolated=interpolated)
