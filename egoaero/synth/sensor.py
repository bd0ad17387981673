"""RGB-D sensor effects: depth noise growing with distance squared, millimetre quantisation (by the writer),
invalid pixels at depth edges, random dropouts, range limits; optional colour noise."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class DepthNoise:
    """Depth sensor model; sigma(z) = sigma0 + k z^2 (metres), as structured-light/ToF sensors behave."""

    sigma0: float
    k: float
    edge_jump: float  # metres: neighbouring depth jump that marks a depth edge
    edge_drop_prob: float  # probability an edge pixel reads invalid
    dropout_blobs: int  # max number of random invalid blobs per frame
    dropout_pixel_prob: float  # isolated invalid pixels
    min_range: float
    max_range: float


def apply_depth_noise(depth: np.ndarray, noise: DepthNoise, rng: np.random.Generator) -> np.ndarray:
    """(H,W) metres, 0 = invalid -> noisy (H,W) metres, 0 = invalid."""
    z = depth.astype(np.float64)
    valid = z > 0
    out = z + rng.normal(0.0, 1.0, z.shape) * (noise.sigma0 + noise.k * z**2)
    # Depth edges: mixed pixels at discontinuities are dropped by real sensors.
    big = np.where(valid, z, 0.0).astype(np.float32)
    jump = cv2.dilate(big, np.ones((3, 3), np.uint8)) - cv2.erode(np.where(valid, big, 1e3).astype(np.float32),
                                                                   np.ones((3, 3), np.uint8))
    edges = jump > noise.edge_jump
    out[edges & (rng.random(z.shape) < noise.edge_drop_prob)] = 0.0
    h, w = z.shape
    holes = np.zeros((h, w), np.uint8)
    for _ in range(int(rng.integers(0, noise.dropout_blobs + 1))):
        c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        axes = (int(rng.integers(2, 12)), int(rng.integers(2, 8)))
        cv2.ellipse(holes, c, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
    out[holes > 0] = 0.0
    out[rng.random(z.shape) < noise.dropout_pixel_prob] = 0.0
    out[~valid | (out < noise.min_range) | (out > noise.max_range)] = 0.0
    return out.astype(np.float32)


def apply_rgb_noise(rgb: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Additive Gaussian colour noise (std in 8-bit levels); sigma 0 returns the input."""
    if sigma <= 0:
        return rgb
    return np.clip(rgb.astype(np.float32) + rng.normal(0, sigma, rgb.shape), 0, 255).astype(np.uint8)
