"""What a monocular hand estimator (HaWoR-like) gives: the true articulation with angular noise, a per-sequence
global depth bias along the viewing ray plus per-frame jitter, and a few missed frames."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.geometry import so3
from egoaero.hand.model import OpenHand


@dataclass(frozen=True)
class EstimatorNoise:
    articulation_deg: float  # per-bone, per-axis std of the articulation error
    global_rotation_deg: float  # per-frame std of the root orientation error
    depth_bias: tuple[float, float]  # |bias| range along the viewing ray, metres (sign drawn per sequence)
    depth_jitter: float  # per-frame std along the ray, metres
    lateral_jitter: float  # per-frame std across the ray, metres
    missing_fraction: float  # fraction of frames the estimator misses (in short runs)


@dataclass(frozen=True)
class EstimatedHand:
    """joints (T,21,3), vertices (T,V,3): camera frame, metres; valid (T,); depth_bias: metres (signed)."""

    joints: np.ndarray
    vertices: np.ndarray
    valid: np.ndarray
    depth_bias: float


def estimate_hand(hand: OpenHand, hand_to_camera: np.ndarray, rotvecs: np.ndarray, noise: EstimatorNoise,
                  rng: np.random.Generator) -> EstimatedHand:
    """Simulated estimator output for true hand poses (T,4,4 hand-to-camera) and articulation (T,16,3)."""
    frames = len(hand_to_camera)
    noisy_rv = rotvecs + rng.normal(0, np.deg2rad(noise.articulation_deg), rotvecs.shape)
    pose = hand_to_camera.copy()
    pose[:, :3, :3] = pose[:, :3, :3] @ so3.exp(rng.normal(0, np.deg2rad(noise.global_rotation_deg), (frames, 3)))
    state = hand.forward(pose, noisy_rv)
    bias = float(rng.uniform(*noise.depth_bias) * rng.choice([-1.0, 1.0]))
    root = state.joints[:, 0]
    ray = root / np.linalg.norm(root, axis=1, keepdims=True)
    along = bias + rng.normal(0, noise.depth_jitter, frames)
    lateral = rng.normal(0, noise.lateral_jitter, (frames, 3))
    lateral -= np.einsum("ij,ij->i", lateral, ray)[:, None] * ray
    shift = ray * along[:, None] + lateral
    joints = state.joints + shift[:, None]
    verts = state.vertices + shift[:, None]
    valid = np.ones(frames, bool)
    missing = int(round(noise.missing_fraction * frames))
    while (~valid).sum() < missing:
        start, run = int(rng.integers(0, frames)), int(rng.integers(1, 4))
        valid[start:start + run] = False
    joints[~valid] = 0.0
    verts[~valid] = 0.0
    return EstimatedHand(joints=joints, vertices=verts.astype(np.float32), valid=valid, depth_bias=bias)
