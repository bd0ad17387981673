"""Head-mounted camera trajectory: looking down at the workspace with human-like head motion.

Camera poses are camera-to-world in OpenCV convention (x right, y down, z forward), metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import brentq
from scipy.spatial.distance import pdist

from egoaero.geometry import so3


@dataclass(frozen=True)
class HeadMotion:
    """Ranges drawn per sequence (metres / degrees)."""

    height: tuple[float, float]  # camera height above the table
    pitch_deg: tuple[float, float]  # looking down
    # Extents over the clip, realised exactly (see head_trajectory): the largest distance / geodesic angle
    # between the camera poses of any two frames, jitter included.
    translation_range: tuple[float, float]
    rotation_range_deg: tuple[float, float]
    jitter_translation: float  # per-frame std, metres
    jitter_rotation_deg: float  # per-frame std, degrees


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(3,3) camera-to-world rotation (OpenCV axes) of a camera at eye looking at target, horizon level."""
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def rotation_extent(rotations: np.ndarray) -> float:
    """Largest geodesic angle between any two of the rotations (T,3,3), radians (the head's rotation extent)."""
    flat = np.asarray(rotations, dtype=np.float64).reshape(-1, 9)
    # tr(Ri^T Rj) is the dot product of the flattened matrices: all pairs in one product, no (T,T,3,3) array.
    cos = (flat @ flat.T - 1.0) / 2.0
    return float(np.arccos(np.clip(cos.min(), -1.0, 1.0)))


def translation_extent(points: np.ndarray) -> float:
    """Largest distance between any two of the points (T,3), metres (the head's translation extent)."""
    points = np.asarray(points, dtype=np.float64)
    return float(pdist(points).max()) if len(points) > 1 else 0.0


def _smooth_path(rng: np.random.Generator, t: np.ndarray, dims: int) -> np.ndarray:
    """Sum of low-frequency sinusoids (0.1-0.5 Hz), (T,dims), zero at t=0, unit extent (largest distance between
    any two samples)."""
    out = np.zeros((len(t), dims))
    for d in range(dims):
        for _ in range(2):
            f, ph, a = rng.uniform(0.1, 0.5), rng.uniform(0, 2 * np.pi), rng.uniform(0.5, 1.0)
            out[:, d] += a * (np.sin(2 * np.pi * f * t + ph) - np.sin(ph))
    return out / max(translation_extent(out), 1e-9)


def _lowpass(x: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    y = np.copy(x)
    for i in range(1, len(x)):
        y[i] = alpha * y[i - 1] + (1 - alpha) * x[i]
    return y


def _scale_to_extent(extent_at: Callable[[float], float], target: float, start: float = 1.0) -> float:
    """A scale s >= 0 of a path's smooth part at which extent_at(s) == target.

    extent_at(0) is the extent of what is not scaled (jitter, or a fixed part); when that alone reaches the
    target, 0. Otherwise the root is bracketed by doubling from `start` and found by Brent's method.
    """
    if extent_at(0.0) >= target:
        return 0.0
    hi = start
    for _ in range(40):
        if extent_at(hi) >= target:
            return float(brentq(lambda s: extent_at(s) - target, 0.0, hi, xtol=1e-12))
        hi *= 2.0
    return hi


def head_trajectory(rng: np.random.Generator, frames: int, fps: float, gaze: np.ndarray,
                    motion: HeadMotion) -> tuple[np.ndarray, dict[str, float]]:
    """Camera-to-world poses (T,4,4) and the drawn ranges.

    gaze: (T,3) world points the person looks at (people keep the manipulated object in view); the camera
    is placed from gaze[0] and turns toward each frame's gaze point, plus head motion and jitter.

    The realised extents over the clip (largest translation distance and largest geodesic rotation between
    any two frames, jitter included) equal the values drawn from `motion.translation_range` and
    `motion.rotation_range_deg`. Turning toward the gaze and the head's own rotation compose into more than
    either alone (a 10 cm head translation while fixating 0.6 m away is already ~10 degrees), so the smooth
    part of the composed rotation is rescaled (head_rotation_scale in the returned ranges) until the clip's
    extent is the drawn one; the camera then turns partly toward the gaze (scale < 1) or beyond it (> 1).
    """
    t = np.arange(frames) / fps
    workspace = gaze[0]
    height = rng.uniform(*motion.height)
    pitch = np.deg2rad(rng.uniform(*motion.pitch_deg))
    yaw = np.deg2rad(rng.uniform(-20, 20))
    dist = height / np.tan(pitch)
    eye0 = workspace + np.array([-np.cos(yaw) * dist, -np.sin(yaw) * dist, height])
    trans_range = rng.uniform(*motion.translation_range)
    rot_range = np.deg2rad(rng.uniform(*motion.rotation_range_deg))
    trans_smooth = _smooth_path(rng, t, 3)  # unit extent
    head_rot = _smooth_path(rng, t, 3) * rot_range  # rotation vectors, radians, camera axes
    trans_jitter = _lowpass(rng.normal(0, motion.jitter_translation, (frames, 3)))
    rot_jitter = so3.exp(_lowpass(rng.normal(0, np.deg2rad(motion.jitter_rotation_deg), (frames, 3))))

    s_trans = _scale_to_extent(lambda s: translation_extent(s * trans_smooth + trans_jitter), trans_range)
    poses = np.tile(np.eye(4), (frames, 1, 1))
    poses[:, :3, 3] = eye0 + s_trans * trans_smooth + trans_jitter

    fixation = np.stack([look_at(poses[i, :3, 3], gaze[i]) for i in range(frames)])
    smooth = fixation @ so3.exp(head_rot)  # head rotation in the camera's own axes, on top of the turn to the gaze
    # Rescale about the clip's mean orientation, not the first frame: shrinking toward the middle keeps the
    # camera's largest deviation from its gaze direction about half as large, so the object stays in view.
    centre = so3.project_to_so3(smooth.sum(axis=0))
    relative = so3.log(centre.T @ smooth)  # (T,3) rotation vectors from the centre, radians

    def composed(s: float) -> np.ndarray:
        return centre @ so3.exp(s * relative) @ rot_jitter

    s_rot = _scale_to_extent(lambda s: rotation_extent(composed(s)), rot_range)
    poses[:, :3, :3] = composed(s_rot)
    rel = so3.geodesic_distance(poses[:1, :3, :3], poses[:, :3, :3])
    return poses, {"camera_height_m": float(height), "pitch_deg": float(np.rad2deg(pitch)),
                   "head_translation_range_m": float(trans_range), "head_rotation_range_deg": float(np.rad2deg(rot_range)),
                   "head_translation_extent_m": translation_extent(poses[:, :3, 3]),
                   "head_rotation_extent_deg": float(np.rad2deg(rotation_extent(poses[:, :3, :3]))),
                   "head_rotation_scale": float(s_rot),
                   "camera_rotation_max_deg": float(np.rad2deg(rel.max()))}
