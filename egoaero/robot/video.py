"""Rollout videos: an env with a render system, and its frames written as MP4 (OpenCV's FFmpeg writer)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from egoaero.config import ConfigError


def rendering_env(make: Any, backend: str) -> Any:
    """`make(render_backend=..., render_mode="rgb_array")`, the env that renders; one ConfigError naming what to
    install or set when SAPIEN finds no render device for `backend` (cpu: Mesa >= 24's lavapipe)."""
    try:
        return make(render_backend=backend, render_mode="rgb_array")
    except RuntimeError as err:
        if "render" not in str(err).lower() and "vulkan" not in str(err).lower():
            raise
        raise ConfigError(f"policy.video={backend} needs a SAPIEN render device and found none ({str(err).strip()}): "
                          "install Mesa >= 24's lavapipe Vulkan driver (scripts/setup_system.sh) or set "
                          "policy.video=none") from None


def frame_rgb(image: Any) -> np.ndarray:
    """(H,W,3) uint8 RGB of one env.render() result ((1,H,W,3) or (H,W,3), torch or numpy)."""
    a = image.cpu().numpy() if hasattr(image, "cpu") else np.asarray(image)
    return np.ascontiguousarray(a[0] if a.ndim == 4 else a, dtype=np.uint8)


def write_mp4(frames: list[np.ndarray], path: Path, fps: float) -> None:
    """Write (H,W,3) uint8 RGB frames as an MP4 (mp4v) at `fps`; through a temp file, renamed when complete."""
    if not frames:
        raise ValueError(f"{path}: no frames to write")
    h, w = frames[0].shape[:2]
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
    if not writer.isOpened():
        raise RuntimeError(f"{path}: OpenCV cannot write MP4 (its FFmpeg backend is missing)")
    try:
        for f in frames:
            writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    os.replace(tmp, path)
