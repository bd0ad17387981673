"""Assemble the demo: hand (camera frame), object poses (object-to-camera), camera trajectory (camera-to-world)
and the table plane (world) become one trajectory in the table frame."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from egoaero.geometry.plane import Plane
from egoaero.geometry.se3 import transform_points
from egoaero.demo.smoothing import smooth_poses, smooth_translations
from egoaero.slam.table import table_frame

FORMAT = "egoaero-demo/1"


@dataclass(frozen=True)
class AssembleConfig:
    object_smoothing_frames: int = 5   # centred window, frames (1 = off)
    hand_smoothing_frames: int = 5     # the hand root translation only (the articulation is left as estimated)

    def __post_init__(self) -> None:
        for name in ("object_smoothing_frames", "hand_smoothing_frames"):
            value = getattr(self, name)
            if value < 1 or value % 2 == 0:
                raise ValueError(f"assemble.{name} must be an odd number >= 1, got {value}")


@dataclass
class Demo:
    """One hand-object demo in the table frame (z up out of the table, origin under the object's initial
    position, x toward the person), metres. T frames, V hand vertices.

    Attributes:
        hand_vertices: (T,V,3) float32 table frame (NaN where the hand is not valid).
        hand_joints: (T,21,3) table frame, MANO joint order.
        hand_valid: (T,) bool. hand_interpolated: (T,) bool (valid frames filled across a short gap).
        hand_faces: (F,3) int; hand_label: (V,) int Region; hand_finger: (V,) int (-1 palm);
        hand_chain_weight: (V,) float in [0,1].
        object_poses: (T,4,4) object(canonical)-to-table (NaN where not valid); object_valid: (T,) bool.
        camera_poses: (T,4,4) camera-to-table.
        table_from_world: (4,4) world(first camera)-to-table.
        header: the JSON header (format, frames, fps, units, frames' names, paths, provenance).
    """

    hand_vertices: np.ndarray
    hand_joints: np.ndarray
    hand_valid: np.ndarray
    hand_interpolated: np.ndarray
    hand_faces: np.ndarray
    hand_label: np.ndarray
    hand_finger: np.ndarray
    hand_chain_weight: np.ndarray
    object_poses: np.ndarray
    object_valid: np.ndarray
    camera_poses: np.ndarray
    table_from_world: np.ndarray
    header: dict = field(default_factory=dict)

    ARRAYS = ("hand_vertices", "hand_joints", "hand_valid", "hand_interpolated", "hand_faces", "hand_label",
              "hand_finger", "hand_chain_weight", "object_poses", "object_valid", "camera_poses", "table_from_world")

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in self.ARRAYS}


def _up_from_camera(camera_to_world: np.ndarray, object_world: np.ndarray) -> Plane:
    """Without a fitted table: a plane through the object, normal = the first camera's up (-y in OpenCV)."""
    up = -camera_to_world[:3, 1]
    return Plane(up, float(-up @ object_world))


def table_from_world(camera_poses: np.ndarray, object_poses: np.ndarray, object_valid: np.ndarray,
                     plane: Plane | None) -> np.ndarray:
    """(4,4) world-to-table transform from the camera trajectory (T,4,4 camera-to-world), object poses (T,4,4
    object-to-camera) and the table plane (world, normal up) or None."""
    if object_valid.any():
        f = int(np.flatnonzero(object_valid)[0])
        object_world = (camera_poses[f] @ object_poses[f])[:3, 3]
    else:  # no object pose: the point of the table straight ahead of the first camera
        object_world = camera_poses[0][:3, 3] + 0.5 * camera_poses[0][:3, 2]
    if plane is None:
        plane = _up_from_camera(camera_poses[0], object_world)
    return table_frame(plane, object_world, camera_poses[0][:3, 3])


def assemble(hand_vertices: np.ndarray, hand_joints: np.ndarray, hand_valid: np.ndarray,
             camera_poses: np.ndarray, object_poses: np.ndarray, object_valid: np.ndarray,
             plane: Plane | None, cfg: AssembleConfig) -> tuple[np.ndarray, ...]:
    """The table-frame trajectories.

    Args:
        hand_vertices: (T,V,3), hand_joints: (T,21,3) camera frame, metres; hand_valid: (T,) bool.
        camera_poses: (T,4,4) camera-to-world; object_poses: (T,4,4) object-to-camera; object_valid: (T,) bool.
        plane: the table in the world frame (normal up) or None.

    Returns:
        table_from_world (4,4); hand_vertices (T,V,3) float32 and hand_joints (T,21,3), table frame, the root
        translation smoothed; object_poses (T,4,4) object-to-table, smoothed; camera_poses (T,4,4) camera-to-table.
    """
    W = table_from_world(camera_poses, object_poses, object_valid, plane)
    cam_to_table = W @ camera_poses
    verts = np.full(hand_vertices.shape, np.nan, np.float32)
    joints = np.full(hand_joints.shape, np.nan)
    for t in np.flatnonzero(hand_valid):
        verts[t] = transform_points(cam_to_table[t], hand_vertices[t])
        joints[t] = transform_points(cam_to_table[t], hand_joints[t])
    root = joints[:, 0]
    shift = smooth_translations(root, hand_valid, cfg.hand_smoothing_frames) - root
    shift[~hand_valid] = 0.0
    verts += shift[:, None].astype(np.float32)
    joints += shift[:, None]
    obj = np.full(object_poses.shape, np.nan)
    obj[object_valid] = cam_to_table[object_valid] @ object_poses[object_valid]
    obj = smooth_poses(obj, object_valid, cfg.object_smoothing_frames)
    return W, verts, joints, obj, cam_to_table
