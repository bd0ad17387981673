"""Rigid motion helpers shared by the online tracker and the offline gap filling: the head's motion from stage
ego_motion, and the distance between two object poses."""

from __future__ import annotations

import numpy as np

from egoaero.geometry import se3, so3


def pose_jump(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(degrees, millimetres) between two (4,4) object-to-camera poses: rotation angle, origin distance."""
    return (float(np.degrees(so3.geodesic_distance(a[:3, :3], b[:3, :3]))),
            float(1e3 * np.linalg.norm(a[:3, 3] - b[:3, 3])))


class HeadMotion:
    """The head's motion between frames from stage ego_motion's (T,4,4) camera-to-world poses (None, or a frame
    without a pose: a still head)."""

    def __init__(self, camera_poses: np.ndarray | None = None) -> None:
        self.camera_poses = camera_poses

    def camera(self, frame: int) -> np.ndarray:
        C = self.camera_poses
        if C is None or frame >= len(C) or not np.isfinite(C[frame]).all():
            return np.eye(4)
        return C[frame]

    def between(self, src: int, dst: int) -> np.ndarray:
        """(4,4) camera at frame `src` -> camera at frame `dst`: C_dst^-1 C_src."""
        return se3.inverse(self.camera(dst)) @ self.camera(src)

    def moved(self, pose: np.ndarray, src: int, dst: int) -> np.ndarray:
        """A (4,4) object-to-camera pose at frame `src` as seen from the camera at frame `dst`, the object still in
        the world."""
        return self.between(src, dst) @ pose
