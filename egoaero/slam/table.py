"""The table frame: z up out of the table the object stood on, origin under the object's initial position,
x toward the person (the first camera's position projected onto the table), metres."""

from __future__ import annotations

import numpy as np

from egoaero.geometry.plane import Plane, fit_plane
from egoaero.slam.config import TableConfig


def fit_table(points_world: np.ndarray, cfg: TableConfig, camera_world: np.ndarray,
              near: np.ndarray | None = None) -> Plane | None:
    """The table plane, normal pointing up (toward the camera), in the world frame.

    Args:
        points_world: (N,3) static background points, world frame, metres.
        camera_world: (3,) a camera position above the table, world frame.
        near: (3,) the object's position, world frame, when known: the plane is fitted to the points within
            cfg.near_object of it, so a floor or wall that fills more of the view is not taken for the table.

    Returns:
        None when no plane has consensus.
    """
    points = np.asarray(points_world, float)
    if near is not None:
        close = np.linalg.norm(points - near, axis=1) < cfg.near_object
        if close.sum() >= 100:
            points = points[close]
    if len(points) > cfg.max_points:
        points = points[np.random.default_rng(0).choice(len(points), cfg.max_points, replace=False)]
    fit = fit_plane(points, cfg.inlier_mm * 1e-3, cfg.trials)
    if fit is None:
        return None
    plane = fit[0]
    return plane if plane.signed_distance(camera_world[None])[0] > 0 else Plane(-plane.normal, -plane.offset)


def table_frame(plane: Plane, object_world: np.ndarray, camera_world: np.ndarray) -> np.ndarray:
    """(4,4) world-to-table transform.

    Args:
        plane: the table in the world frame, normal up (egoaero.slam.table.fit_table).
        object_world: (3,) the object's initial position (its frame origin), world frame, metres.
        camera_world: (3,) the first camera position, world frame: x points from the object toward it.
    """
    z = plane.normal / np.linalg.norm(plane.normal)
    origin = object_world - plane.signed_distance(object_world[None])[0] * z
    toward = camera_world - origin
    x = toward - (toward @ z) * z
    if np.linalg.norm(x) < 1e-6:  # camera straight above the object: any in-plane direction will do
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])  # rows: table axes in world coordinates
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R @ origin
    return T
