"""TUM RGB-D trajectory files (`timestamp tx ty tz qx qy qz qw`), the format `evo` reads."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egoaero.geometry.so3 import matrix_from_quaternion, quaternion_from_matrix
from egoaero.io.atomic import atomic_write_text


def tum_text(timestamps: np.ndarray, poses: np.ndarray) -> str:
    """Lines for (T,) seconds and (T,4,4) poses (camera-to-world, metres)."""
    q = quaternion_from_matrix(poses[:, :3, :3])  # (T,4) w, x, y, z
    t = poses[:, :3, 3]
    rows = np.column_stack([timestamps, t, q[:, 1:], q[:, :1]])
    return "# timestamp tx ty tz qx qy qz qw\n" + "".join(" ".join(f"{v:.9f}" for v in r) + "\n" for r in rows)


def write_tum(path: Path, timestamps: np.ndarray, poses: np.ndarray) -> None:
    atomic_write_text(path, tum_text(np.asarray(timestamps, float), np.asarray(poses, float)))


def read_tum(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(T,) timestamps and (T,4,4) poses from a TUM file."""
    data = np.loadtxt(path, comments="#", ndmin=2)
    poses = np.tile(np.eye(4), (len(data), 1, 1))
    poses[:, :3, :3] = matrix_from_quaternion(np.column_stack([data[:, 7], data[:, 4:7]]))
    poses[:, :3, 3] = data[:, 1:4]
    return data[:, 0], poses
