"""The open articulated hand: a procedural, openly licensed (Apache-2.0, this project) MANO-compatible hand.

It has the same interface as the MANO wrapper (egoaero.hand.mano): 16 bones in MANO's kinematic order, 21
keypoints in MANO order, a skinned mesh, and first-class contact regions and finger-chain weights.

Hand frame (right hand): origin at the wrist joint, x toward the middle-finger MCP, y toward the thumb,
z out of the back of the hand (the palm faces -z). Flexion of a finger is a positive rotation about its bone's
local y axis (curling the tip toward the palm); abduction is about the bone's local z axis.

Skinning is rigid (each vertex follows one bone): the synthetic renderer draws each bone as a rigid part, so the
rendered hand and the hand mesh written as ground truth are the same surface. Capsule segments overlap at the
joints, which keeps the surface closed when fingers flex.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from egoaero.hand.regions import HandRegions, label_regions
from egoaero.hand.skeleton import BONE_PARENTS, FINGER_BONES, FINGER_KEYPOINTS, NUM_BONES, NUM_KEYPOINTS


def _rot_z(deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _frame_from_x(x: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    """Rotation whose columns are (x, y, z) with x given and z as close to z_hint as possible."""
    x = x / np.linalg.norm(x)
    z = z_hint - (z_hint @ x) * x
    z /= np.linalg.norm(z)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _rotvec_to_matrix(rv: np.ndarray) -> np.ndarray:
    """Batched Rodrigues, (...,3) -> (...,3,3); kept local so the hand model has no geometry-package coupling."""
    theta = np.linalg.norm(rv, axis=-1, keepdims=True)
    small = theta[..., 0] < 1e-12
    axis = rv / np.where(theta < 1e-12, 1.0, theta)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zeros = np.zeros_like(x)
    k = np.stack([zeros, -z, y, z, zeros, -x, -y, x, zeros], axis=-1).reshape(*rv.shape[:-1], 3, 3)
    s = np.sin(theta)[..., None]
    c = np.cos(theta)[..., None]
    eye = np.broadcast_to(np.eye(3), k.shape)
    r = eye + s * k + (1.0 - c) * (k @ k)
    r[small] = np.eye(3)
    return r


@dataclass(frozen=True)
class HandShape:
    """Rest geometry of the open hand (metres, hand frame). Defaults are an adult right hand (~19 cm long)."""

    scale: float = 1.0


@dataclass(frozen=True)
class HandState:
    """A posed hand.

    vertices: (..., V, 3) metres, in the frame the global pose maps into (camera, world or table).
    joints: (..., 21, 3) metres, same frame, MANO keypoint order.
    bone_transforms: (..., 16, 4, 4) bone-to-frame transforms.
    """

    vertices: np.ndarray
    joints: np.ndarray
    bone_transforms: np.ndarray


# Rest skeleton of the default hand (metres, hand frame). Finger MCP heads and splay (deg about z).
_FINGER_REST = {
    # finger: (mcp head, splay deg, bone lengths proximal/middle/distal, radii at head of each bone + tip)
    "index": ((0.094, 0.026, 0.0), 7.0, (0.042, 0.025, 0.021), (0.0098, 0.0090, 0.0082, 0.0072)),
    "middle": ((0.097, 0.004, 0.0), 0.0, (0.046, 0.029, 0.023), (0.0100, 0.0092, 0.0084, 0.0074)),
    "ring": ((0.091, -0.016, 0.0), -7.0, (0.043, 0.027, 0.022), (0.0095, 0.0087, 0.0080, 0.0070)),
    "little": ((0.082, -0.034, 0.0), -15.0, (0.034, 0.020, 0.019), (0.0085, 0.0078, 0.0072, 0.0064)),
}
_THUMB_CMC = np.array([0.024, 0.020, -0.010])
_THUMB_DIR = np.array([0.58, 0.70, -0.42])
_THUMB_NAIL_HINT = np.array([-0.15, 0.55, 0.82])
_THUMB_LENGTHS = (0.044, 0.032, 0.027)
_THUMB_RADII = (0.0125, 0.0108, 0.0098, 0.0085)


def _capsule(length: float, r0: float, r1: float, n_around: int, n_along: int, n_cap: int) -> trimesh.Trimesh:
    """Tapered capsule along +x from 0 to length in its bone frame (radius r0 at x=0, r1 at x=length)."""
    rings: list[tuple[float, float]] = []  # (x, radius)
    for k in range(n_cap, 0, -1):  # proximal cap
        a = 0.5 * np.pi * k / (n_cap + 1)
        rings.append((-r0 * np.sin(a), r0 * np.cos(a)))
    for k in range(n_along + 1):
        s = k / n_along
        rings.append((s * length, (1 - s) * r0 + s * r1))
    for k in range(1, n_cap + 1):  # distal cap
        a = 0.5 * np.pi * k / (n_cap + 1)
        rings.append((length + r1 * np.sin(a), r1 * np.cos(a)))
    ang = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    verts = [[-r0, 0.0, 0.0]]  # proximal pole
    for x, r in rings:
        verts.extend([[x, r * np.cos(a), r * np.sin(a)] for a in ang])
    verts.append([length + r1, 0.0, 0.0])  # distal pole
    verts_a = np.asarray(verts)
    faces = []
    n = n_around
    for j in range(n):  # proximal fan
        faces.append([0, 1 + (j + 1) % n, 1 + j])
    for i in range(len(rings) - 1):
        b0, b1 = 1 + i * n, 1 + (i + 1) * n
        for j in range(n):
            j1 = (j + 1) % n
            faces.append([b0 + j, b0 + j1, b1 + j])
            faces.append([b0 + j1, b1 + j1, b1 + j])
    last = len(verts_a) - 1
    base = 1 + (len(rings) - 1) * n
    for j in range(n):  # distal fan
        faces.append([base + j, base + (j + 1) % n, last])
    return trimesh.Trimesh(verts_a, np.asarray(faces), process=False)


@dataclass
class OpenHand:
    """The procedural hand model. Build once; `forward` poses it (vectorised over leading dimensions)."""

    shape: HandShape = field(default_factory=HandShape)
    rest_heads: np.ndarray = field(init=False)  # (16,3) bone head positions, hand frame, metres
    rest_rotations: np.ndarray = field(init=False)  # (16,3,3) bone-frame orientation at rest (x along the bone)
    bone_lengths: np.ndarray = field(init=False)  # (16,) metres (0 for the root)
    rest_vertices: np.ndarray = field(init=False)  # (V,3) hand frame, metres
    faces: np.ndarray = field(init=False)  # (F,3) int
    vertex_bone: np.ndarray = field(init=False)  # (V,) bone each vertex is rigidly skinned to
    regions: HandRegions = field(init=False)

    def __post_init__(self) -> None:
        s = self.shape.scale
        heads = np.zeros((NUM_BONES, 3))
        rots = np.tile(np.eye(3), (NUM_BONES, 1, 1))
        lengths = np.zeros(NUM_BONES)
        radii = np.zeros((NUM_BONES, 2))
        for finger, (mcp, splay, lens, rads) in _FINGER_REST.items():
            r = _rot_z(splay)
            head = np.asarray(mcp) * s
            for k, bone in enumerate(FINGER_BONES[finger]):
                heads[bone], rots[bone], lengths[bone] = head, r, lens[k] * s
                radii[bone] = (rads[k] * s, rads[k + 1] * s)
                head = head + r[:, 0] * lens[k] * s
        r_thumb = _frame_from_x(_THUMB_DIR, _THUMB_NAIL_HINT)
        head = _THUMB_CMC * s
        for k, bone in enumerate(FINGER_BONES["thumb"]):
            heads[bone], rots[bone], lengths[bone] = head, r_thumb, _THUMB_LENGTHS[k] * s
            radii[bone] = (_THUMB_RADII[k] * s, _THUMB_RADII[k + 1] * s)
            head = head + r_thumb[:, 0] * _THUMB_LENGTHS[k] * s
        self.rest_heads, self.rest_rotations, self.bone_lengths = heads, rots, lengths

        parts_v, parts_f, parts_b = [], [], []
        offset = 0
        palm = self._palm_mesh()
        for bone in range(NUM_BONES):
            if bone == 0:
                mesh_local, verts_hand = palm, palm.vertices
            else:
                mesh_local = _capsule(lengths[bone], radii[bone, 0], radii[bone, 1], 12, 4, 2)
                verts_hand = mesh_local.vertices @ rots[bone].T + heads[bone]
            parts_v.append(verts_hand)
            parts_f.append(mesh_local.faces + offset)
            parts_b.append(np.full(len(verts_hand), bone))
            offset += len(verts_hand)
        self.rest_vertices = np.concatenate(parts_v)
        self.faces = np.concatenate(parts_f).astype(np.int64)
        self.vertex_bone = np.concatenate(parts_b)
        rest_mesh = trimesh.Trimesh(self.rest_vertices, self.faces, process=False)
        self.regions = label_regions(
            rest_vertices=self.rest_vertices,
            rest_normals=np.asarray(rest_mesh.vertex_normals),
            vertex_bone=self.vertex_bone,
            rest_heads=self.rest_heads,
            rest_rotations=self.rest_rotations,
            bone_lengths=self.bone_lengths,
            rest_joints=self.rest_joints(),
        )

    def _palm_mesh(self) -> trimesh.Trimesh:
        """Convex palm spanning the wrist and the finger bases (hand frame)."""
        s = self.shape.scale
        centres = [((0.004, 0.021, 0.0), 0.0125), ((0.004, -0.021, 0.0), 0.0125), ((0.036, 0.024, -0.003), 0.0135)]
        for finger in ("index", "middle", "ring", "little"):
            centres.append((tuple(self.rest_heads[FINGER_BONES[finger][0]] / s - np.array([0.006, 0, 0])), 0.0105))
        sphere = trimesh.creation.icosphere(subdivisions=2)
        pts = np.concatenate([np.asarray(c) * s + sphere.vertices * r * s for c, r in centres])
        # Flatten palmar/dorsal sides a little: a real palm is ~2.6 cm thick.
        pts[:, 2] = np.clip(pts[:, 2], -0.0125 * s, 0.0115 * s)
        return trimesh.convex.convex_hull(pts)

    # --- kinematics -------------------------------------------------------------------------------------------

    @property
    def num_vertices(self) -> int:
        return len(self.rest_vertices)

    def rest_joints(self) -> np.ndarray:
        """(21,3) keypoints of the rest pose, hand frame, metres."""
        eye = np.tile(np.eye(4), (NUM_BONES, 1, 1))
        eye[:, :3, :3] = self.rest_rotations
        eye[:, :3, 3] = self.rest_heads
        return self._keypoints(eye)

    def _keypoints(self, bones: np.ndarray) -> np.ndarray:
        """Keypoints (...,21,3) from bone transforms (...,16,4,4)."""
        out = np.zeros((*bones.shape[:-3], NUM_KEYPOINTS, 3))
        out[..., 0, :] = bones[..., 0, :3, 3]
        for finger, bone_ids in FINGER_BONES.items():
            kps = FINGER_KEYPOINTS[finger]
            for k, bone in enumerate(bone_ids):
                out[..., kps[k], :] = bones[..., bone, :3, 3]
            last = bone_ids[-1]
            out[..., kps[3], :] = bones[..., last, :3, 3] + bones[..., last, :3, 0] * self.bone_lengths[last]
        return out

    def forward(self, global_pose: np.ndarray, local_rotvecs: np.ndarray) -> HandState:
        """Pose the hand.

        global_pose: (...,4,4) hand-to-frame transform (the frame of the output: camera, world or table).
        local_rotvecs: (...,16,3) axis-angle rotation of each bone in its own rest frame, radians; entry 0 (root)
            is ignored (the global pose places the root).
        """
        global_pose = np.asarray(global_pose, dtype=np.float64)
        lead = global_pose.shape[:-2]
        local = _rotvec_to_matrix(np.asarray(local_rotvecs, dtype=np.float64).reshape(*lead, NUM_BONES, 3))
        bones = np.zeros((*lead, NUM_BONES, 4, 4))
        bones[..., 0, :, :] = global_pose
        rest = np.tile(np.eye(4), (NUM_BONES, 1, 1))
        rest[:, :3, :3] = self.rest_rotations
        rest[:, :3, 3] = self.rest_heads
        for bone in range(1, NUM_BONES):
            parent = BONE_PARENTS[bone]
            # Relative rest transform parent -> bone (rotation via R^T: rest frames are exact rotations).
            rel = np.eye(4)
            rel[:3, :3] = rest[parent, :3, :3].T @ rest[bone, :3, :3]
            rel[:3, 3] = rest[parent, :3, :3].T @ (rest[bone, :3, 3] - rest[parent, :3, 3])
            t = bones[..., parent, :, :] @ rel
            t[..., :3, :3] = t[..., :3, :3] @ local[..., bone, :, :]
            bones[..., bone, :, :] = t
        # Rigid skinning: v' = A_b inv(Rest_b) v.
        inv_rest_rot = np.transpose(self.rest_rotations, (0, 2, 1))
        v_local = np.einsum("vij,vj->vi", inv_rest_rot[self.vertex_bone], self.rest_vertices - self.rest_heads[self.vertex_bone])
        a = bones[..., self.vertex_bone, :, :]
        verts = np.einsum("...vij,vj->...vi", a[..., :3, :3], v_local) + a[..., :3, 3]
        return HandState(vertices=verts, joints=self._keypoints(bones), bone_transforms=bones)

    def bone_meshes(self) -> list[trimesh.Trimesh]:
        """Each bone's part of the mesh in that bone's own frame (for rigid-part rendering)."""
        parts = []
        for bone in range(NUM_BONES):
            idx = np.flatnonzero(self.vertex_bone == bone)
            remap = np.full(self.num_vertices, -1)
            remap[idx] = np.arange(len(idx))
            faces = remap[self.faces[np.all(self.vertex_bone[self.faces] == bone, axis=1)]]
            local = (self.rest_vertices[idx] - self.rest_heads[bone]) @ self.rest_rotations[bone]
            parts.append(trimesh.Trimesh(local, faces, process=False))
        return parts

    def mesh(self, vertices: np.ndarray) -> trimesh.Trimesh:
        """A trimesh of posed vertices (V,3)."""
        return trimesh.Trimesh(vertices, self.faces, process=False)
