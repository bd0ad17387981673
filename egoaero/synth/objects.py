"""Built-in procedural daily objects and user meshes for the synthetic generator.

Object frame: metres, z up, origin at the centre of the footprint on the table (the object rests on z = 0).
Each object carries a grasp specification the motion generator uses: where a right hand holds it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import trimesh

from egoaero.synth.texture import feature_texture, plain_texture


@dataclass(frozen=True)
class GraspSpec:
    """How a right hand holds the object (object frame, metres).

    kind: "side" (palm toward the object axis, thumb up, fingers wrapping horizontally) or
          "top" (palm down over the object, fingers across its long x axis).
    centre: (3,) grasp centre the palm faces.
    approach: (3,) unit direction from the hand toward the centre (side: horizontal; top: (0,0,-1)).
    """

    kind: str
    centre: tuple[float, float, float]
    approach: tuple[float, float, float]


@dataclass(frozen=True)
class SynthObject:
    """A textured object: mesh (object frame, metres) with per-vertex UVs, its texture and grasp."""

    name: str
    mesh: trimesh.Trimesh
    uv: np.ndarray  # (V,2) in [0,1], aligned with mesh.vertices
    texture: np.ndarray  # (H,W,3) uint8 RGB
    grasp: GraspSpec
    low_texture: bool = False


def cylindrical_uv(mesh: trimesh.Trimesh, axis: int = 2) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Unmerge vertices and map u = angle about `axis`, v = position along it, fixing the seam per face.

    Returns the unmerged mesh (same surface) and (V,2) UVs. Textures repeat twice around so prints are not
    stretched on wide objects.
    """
    m = mesh.copy()
    m.unmerge_vertices()
    v = m.vertices
    a, b = [(1, 2), (2, 0), (0, 1)][axis]
    ang = np.arctan2(v[:, b], v[:, a])
    u = (ang / (2 * np.pi)) % 1.0
    along = v[:, axis]
    span = max(float(np.ptp(along)), 1e-6)
    vv = (along - along.min()) / span
    uf = u[m.faces]
    wrap = (uf.max(axis=1) - uf.min(axis=1)) > 0.5
    uf[wrap] = np.where(uf[wrap] < 0.5, uf[wrap] + 1.0, uf[wrap])
    u_out = np.empty_like(u)
    u_out[m.faces.reshape(-1)] = uf.reshape(-1)
    return m, np.stack([u_out * 2.0, vv], axis=1)


def _revolve(profile: list[tuple[float, float]], sections: int = 48) -> trimesh.Trimesh:
    """Surface of revolution of a (radius, height) polyline about z."""
    return trimesh.creation.revolve(np.asarray(profile, dtype=np.float64), sections=sections)


def _mug() -> trimesh.Trimesh:
    r, h = 0.040, 0.095
    body = trimesh.creation.cylinder(radius=r, height=h, sections=48)
    body.apply_translation([0, 0, h / 2])
    handle = trimesh.creation.torus(major_radius=0.028, minor_radius=0.0075, major_sections=32, minor_sections=12)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([r, 0, h / 2])
    keep = handle.triangles_center[:, 0] > r - 0.004  # drop the half of the ring buried in the body
    handle.update_faces(keep)
    handle.remove_unreferenced_vertices()
    return trimesh.util.concatenate([body, handle])


def _banana() -> trimesh.Trimesh:
    """A curved tube lying on the table, bending in the horizontal plane along x."""
    n_along, n_around, bend_r, span = 40, 16, 0.13, np.deg2rad(95)
    t = np.linspace(-0.5, 0.5, n_along)
    ang = t * span
    centre = np.stack([bend_r * np.sin(ang), bend_r * (1 - np.cos(ang)) - 0.02, np.zeros_like(t)], 1)
    radius = 0.0055 + 0.013 * np.cos(np.pi * t) ** 0.7
    tangent = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(t)], 1)
    normal = np.stack([-np.sin(ang), np.cos(ang), np.zeros_like(t)], 1)
    up = np.array([0.0, 0.0, 1.0])
    phi = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    ring = centre[:, None, :] + radius[:, None, None] * (
        np.cos(phi)[None, :, None] * normal[:, None, :] + np.sin(phi)[None, :, None] * up
    )
    verts = ring.reshape(-1, 3)
    faces = []
    for i in range(n_along - 1):
        for j in range(n_around):
            a, b = i * n_around + j, i * n_around + (j + 1) % n_around
            c, d = a + n_around, b + n_around
            faces += [[a, c, b], [b, c, d]]
    start, end = len(verts), len(verts) + 1
    verts = np.vstack([verts, centre[0] - tangent[0] * 0.004, centre[-1] + tangent[-1] * 0.004])
    last = (n_along - 1) * n_around
    for j in range(n_around):
        faces.append([start, j, (j + 1) % n_around])
        faces.append([end, last + (j + 1) % n_around, last + j])
    mesh = trimesh.Trimesh(verts, np.asarray(faces), process=True)
    mesh.fix_normals()
    mesh.apply_translation([0, 0, radius.max()])
    return mesh


def _tool_handle() -> trimesh.Trimesh:
    """A screwdriver-like tool lying along x: a thick handle and a thin shaft."""
    handle = trimesh.creation.capsule(height=0.10, radius=0.016, count=[24, 12])
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    shaft = trimesh.creation.cylinder(radius=0.0042, height=0.09, sections=16)
    shaft.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    shaft.apply_translation([0.05 + 0.016 + 0.045 - 0.01, 0, 0])
    mesh = trimesh.util.concatenate([handle, shaft])
    mesh.apply_translation([-0.03, 0, 0.016])
    return mesh


def _box() -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=[0.085, 0.056, 0.125])
    mesh = mesh.subdivide().subdivide().subdivide()
    mesh.apply_translation([0, 0, 0.0625])
    return mesh


def _ball() -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.036)
    mesh.apply_translation([0, 0, 0.036])
    return mesh


# name -> (mesh builder, UV axis, grasp, low texture)
_SIDE = (0.0, 1.0, 0.0)  # grasp centre is approached along +y of the object frame
_BUILDERS: dict[str, tuple[Callable[[], trimesh.Trimesh], int, GraspSpec, bool]] = {
    "mug": (_mug, 2, GraspSpec("side", (0.0, 0.0, 0.050), _SIDE), False),
    "bottle": (lambda: _revolve([(0, 0), (0.031, 0), (0.033, 0.006), (0.033, 0.125), (0.027, 0.15), (0.014, 0.172),
                                  (0.013, 0.19), (0.0145, 0.192), (0.0145, 0.208), (0, 0.208)]), 2,
               GraspSpec("side", (0.0, 0.0, 0.075), _SIDE), False),
    "box": (_box, 2, GraspSpec("side", (0.0, 0.0, 0.065), _SIDE), False),
    "can": (lambda: _revolve([(0, 0), (0.029, 0), (0.033, 0.008), (0.033, 0.112), (0.030, 0.120), (0.030, 0.122),
                               (0, 0.122)]), 2, GraspSpec("side", (0.0, 0.0, 0.060), _SIDE), False),
    "jar": (lambda: _revolve([(0, 0), (0.036, 0), (0.040, 0.006), (0.040, 0.088), (0.036, 0.092), (0.038, 0.094),
                               (0.038, 0.108), (0.0, 0.108)]), 2, GraspSpec("side", (0.0, 0.0, 0.055), _SIDE), False),
    "tool_handle": (_tool_handle, 0, GraspSpec("top", (-0.03, 0.0, 0.016), (0.0, 0.0, -1.0)), False),
    "banana": (_banana, 0, GraspSpec("top", (0.0, 0.0, 0.018), (0.0, 0.0, -1.0)), False),
    "ball": (_ball, 2, GraspSpec("side", (0.0, 0.0, 0.036), _SIDE), True),
}

OBJECT_NAMES: tuple[str, ...] = tuple(_BUILDERS)


def make_object(name: str, rng: np.random.Generator) -> SynthObject:
    """A built-in object with a seeded texture. Raises KeyError naming the known objects."""
    if name not in _BUILDERS:
        raise KeyError(f"unknown object '{name}'; built-in objects: {', '.join(OBJECT_NAMES)}")
    build, axis, grasp, low = _BUILDERS[name]
    mesh, uv = cylindrical_uv(build(), axis)
    texture = plain_texture(rng) if low else feature_texture(rng)
    return SynthObject(name=name, mesh=mesh, uv=uv, texture=texture, grasp=grasp, low_texture=low)


def load_user_object(path: Path, rng: np.random.Generator) -> SynthObject:
    """Any mesh file trimesh reads (OBJ/PLY/GLB/glTF, metres), re-based onto the table and given a texture.

    The mesh keeps its orientation; its footprint centre is moved to the origin and its lowest point to z = 0.
    Objects taller than wide are side-grasped at mid height; flat or long ones are top-grasped.
    """
    loaded = trimesh.load(str(path), force="mesh", process=True)
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ValueError(f"{path}: no triangles found (expected a mesh file in metres)")
    mesh = loaded.copy()
    extents = mesh.bounds[1] - mesh.bounds[0]
    if extents.max() > 1.0 or extents.max() < 0.01:
        raise ValueError(f"{path}: object extents {extents.round(3).tolist()} m; expected metres (0.01-1 m)")
    centre = mesh.bounds.mean(axis=0)
    mesh.apply_translation([-centre[0], -centre[1], -mesh.bounds[0, 2]])
    height = float(mesh.bounds[1, 2])
    if height >= 0.8 * min(extents[0], extents[1]):
        grasp = GraspSpec("side", (0.0, 0.0, 0.5 * height), _SIDE)
        axis = 2
    else:
        grasp = GraspSpec("top", (0.0, 0.0, 0.5 * height), (0.0, 0.0, -1.0))
        axis = int(np.argmax(extents[:2]))
    mesh, uv = cylindrical_uv(mesh, axis)
    return SynthObject(name=Path(path).stem, mesh=mesh, uv=uv, texture=feature_texture(rng), grasp=grasp)
