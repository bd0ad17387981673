"""The object as retargeting sees it: where the robot's fingertips press, and what the rest of the hand must clear.

A human fingertip in contact lies on the object's surface (contact_opt put it within the contact tolerance). A
PD-driven robot fingertip aimed at that same point stops there with no force behind it, and the object slips out
of the hand. Its target is therefore the nearest surface point pressed in along the inward normal by a squeeze
depth: the finger stops on the surface short of its target, and the drive's error is the grip.

The robot's palm and thumb base are bulkier than a human's, where the human palm and thenar rest on the object:
placed on the human palm, they sit inside the object, and in simulation the object pushes the whole hand back
before a fingertip arrives. Retargeting therefore keeps the robot's collision surfaces (points on each link's
convex hull, which is what PhysX collides) outside the object, except the pressing fingertips.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh
from pytorch_kinematics.urdf_parser_py.urdf import URDF

from egoaero.contact.gaps import batched_signed_distances
from egoaero.geometry.surface import SurfaceSamples
from egoaero.robot.kinematics import origin_matrix

SURFACE_SAMPLES = 4000  # object surface samples the targets are measured against
_NEAR = 0.02  # metres: a fingertip farther than this from the surface is not pressed, whatever the contact flag


@dataclass(frozen=True, eq=False)
class GraspTargets:
    """Where the robot's fingertips should press, and the object they press on.

    Attributes:
        tips: (T,5,3) fingertip targets thumb..little, table frame, metres (meaningful where `contact`).
        contact: (T,5) bool fingers in contact with the object.
        object_poses: (T,4,4) object-to-table; object_valid: (T,) bool. None: no clearance term.
        surface: the object's surface samples, object frame.
    """

    tips: np.ndarray
    contact: np.ndarray
    object_poses: np.ndarray | None = None
    object_valid: np.ndarray | None = None
    surface: SurfaceSamples | None = None


def grasp_targets(human_tips: np.ndarray, contact: np.ndarray, object_poses: np.ndarray, object_valid: np.ndarray,
                  surface: SurfaceSamples, squeeze: float) -> GraspTargets:
    """Fingertip targets pressed `squeeze` metres into the object.

    Args:
        human_tips: (T,5,3) the contact-optimized human fingertips thumb..little, table frame, metres.
        contact: (T,5) bool fingers in contact (egoaero.robot.task.finger_contact).
        object_poses: (T,4,4) object-to-table; object_valid: (T,) bool.
        surface: samples of the object mesh, object frame.
        squeeze: metres, the press depth along the inward normal.
    """
    tips = np.asarray(human_tips, float)
    press = np.asarray(contact, bool) & np.asarray(object_valid, bool)[:, None] & np.isfinite(tips).all(axis=-1)
    out = tips.copy()
    frames = np.flatnonzero(press.any(axis=1))
    if len(frames):
        poses = np.asarray(object_poses, float)[frames]
        dist, normal, nearest = batched_signed_distances(np.nan_to_num(tips[frames]), poses, surface, _NEAR,
                                                         nearest=True, workers=1)
        near = np.isfinite(dist)
        out[frames] = np.where(near[..., None], nearest - squeeze * normal, tips[frames])
        press[frames] &= near
    return GraspTargets(tips=np.where(press[..., None], out, tips), contact=press,
                        object_poses=np.asarray(object_poses, float), object_valid=np.asarray(object_valid, bool),
                        surface=surface)


@lru_cache(maxsize=4)
def link_surface_points(urdf: Path, per_link: int) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """Points on the convex hull of every link's collision mesh (PhysX collides convex hulls of mesh shapes).

    Returns: link names (L,), points (L*per_link, 3) metres in their link's frame, link row (L*per_link,) int.
    Deterministic (fixed sampling seed).
    """
    robot = URDF.from_xml_string(Path(urdf).read_bytes())
    names, points = [], []
    for link in robot.links:
        meshes = []
        for c in link.collisions:
            if getattr(c.geometry, "filename", None) is None:
                continue
            m = trimesh.load(Path(urdf).parent / c.geometry.filename, force="mesh")
            hull = m.convex_hull
            if c.origin is not None:
                hull.apply_transform(origin_matrix(c.origin))
            meshes.append(hull)
        if not meshes:
            continue
        mesh = trimesh.util.concatenate(meshes)
        pts, _ = trimesh.sample.sample_surface(mesh, per_link, seed=np.random.default_rng(0))
        names.append(link.name)
        points.append(np.asarray(pts, float))
    rows = np.repeat(np.arange(len(names)), per_link)
    return tuple(names), np.concatenate(points), rows
