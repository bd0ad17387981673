"""Head-mounted camera trajectory: looking down at the workspace with human-like head motion.

Camera poses are camera-to-world in OpenCV convention (x right, y down, z forward), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.geometry import so3


@dataclass(frozen=True)
class HeadMotion:
    """Ranges drawn per sequence (metres / degrees)."""

    height: tuple[float, float]  # camera height above the table
    pitch_deg: tuple[float, float]  # looking down
    translation_range: tuple[float, float]  # extent of head translation over the clip
    rotation_range_deg: tuple[float, float]  # extent of head rotation over the clip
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


def _smooth_path(rng: np.random.Generator, t: np.ndarray, dims: int) -> np.ndarray:
    """Sum of low-frequency sinusoids (0.1-0.5 Hz), (T,dims), zero at t=0, unit max extent."""
    out = np.zeros((len(t), dims))
    for d in range(dims):
        for _ in range(2):
            f, ph, a = rng.uniform(0.1, 0.5), rng.uniform(0, 2 * np.pi), rng.uniform(0.5, 1.0)
            out[:, d] += a * (np.sin(2 * np.pi * f * t + ph) - np.sin(ph))
    extent = np.linalg.norm(out.max(0) - out.min(0))
    return out / max(extent, 1e-9)


def _lowpass(x: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    y = np.copy(x)
    for i in range(1, len(x)):
        y[i] = alpha * y[i - 1] + (1 - alpha) * x[i]
    return y


def head_trajectory(rng: np.random.Generator, frames: int, fps: float, gaze: np.ndarray,
                    motion: HeadMotion) -> tuple[np.ndarray, dict[str, float]]:
    """Camera-to-world poses (T,4,4) and the drawn ranges.

    gaze: (T,3) world points the person looks at (people keep the manipulated object in view); the camera
    is placed from gaze[0] and turns toward each frame's gaze point, plus head motion and jitter.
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
    trans = _smooth_path(rng, t, 3) * trans_range
    rot = _smooth_path(rng, t, 3) * rot_range
    trans += _lowpass(rng.normal(0, motion.jitter_translation, (frames, 3)))
    rot += _lowpass(rng.normal(0, np.deg2rad(motion.jitter_rotation_deg), (frames, 3)))
    poses = np.tile(np.eye(4), (frames, 1, 1))
    poses[:, :3, 3] = eye0 + trans
    gaze_rot = np.stack([look_at(poses[i, :3, 3], gaze[i]) for i in range(frames)])
    poses[:, :3, :3] = gaze_rot @ so3.exp(rot)  # head rotation in the camera's own axes
    rel = so3.geodesic_distance(poses[:1, :3, :3], poses[:, :3, :3])
    return poses, {"camera_height_m": float(height), "pitch_deg": float(np.rad2deg(pitch)),
                   "head_translation_range_m": float(trans_range), "head_rotation_range_deg": float(np.rad2deg(rot_range)),
                   "camera_rotation_max_deg": float(np.rad2deg(rel.max()))}
