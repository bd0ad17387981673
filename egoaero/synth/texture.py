"""Procedural textures: enough corners and blobs for SIFT/ORB on textured objects, or almost none on purpose."""

from __future__ import annotations

import cv2
import numpy as np


def feature_texture(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    """A print-like texture (size,size,3) uint8 RGB: a base colour, stripes, blobs, glyph-like marks, grain."""
    base = rng.uniform(60, 220, size=3)
    img = np.empty((size, size, 3), np.uint8)
    img[:] = base.astype(np.uint8)
    for _ in range(int(rng.integers(2, 5))):  # wide stripes (packaging bands)
        y0, h = int(rng.integers(0, size)), int(rng.integers(size // 20, size // 6))
        img[y0 : y0 + h] = rng.uniform(20, 240, size=3).astype(np.uint8)
    for _ in range(int(rng.integers(25, 45))):  # blobs and boxes
        c = tuple(int(v) for v in rng.uniform(0, 255, size=3))
        x, y = (int(v) for v in rng.integers(0, size, size=2))
        r = int(rng.integers(size // 60, size // 12))
        if rng.random() < 0.5:
            cv2.circle(img, (x, y), r, c, -1, lineType=cv2.LINE_AA)
        else:
            cv2.rectangle(img, (x - r, y - r // 2), (x + r, y + r // 2), c, -1)
    fonts = (cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_TRIPLEX)
    letters = "ABCDEFGHKMNPRSTXYZ0123456789"
    for _ in range(int(rng.integers(10, 20))):  # glyphs: high-contrast corners at many scales
        text = "".join(rng.choice(list(letters), size=int(rng.integers(2, 6))))
        c = tuple(int(v) for v in rng.choice([rng.uniform(0, 60, 3), rng.uniform(200, 255, 3)]))
        org = (int(rng.integers(0, size - 60)), int(rng.integers(20, size)))
        cv2.putText(img, text, org, fonts[int(rng.integers(len(fonts)))], float(rng.uniform(0.6, 1.8)), c, 2,
                    cv2.LINE_AA)
    grain = rng.normal(0, 6, size=img.shape)
    return np.clip(img + grain, 0, 255).astype(np.uint8)


def plain_texture(rng: np.random.Generator, size: int = 64) -> np.ndarray:
    """A nearly uniform texture (deliberately low-texture objects)."""
    base = rng.uniform(80, 230, size=3)
    img = np.ones((size, size, 3)) * base + rng.normal(0, 1.5, size=(size, size, 3))
    return np.clip(img, 0, 255).astype(np.uint8)


def wood_texture(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    """Table-top texture: low-frequency grain with some knots, so the background has trackable structure."""
    y, x = np.mgrid[0:size, 0:size].astype(np.float64)
    freq = rng.uniform(0.04, 0.08)
    warp = 12 * np.sin(x / rng.uniform(40, 90)) + 6 * np.sin(y / rng.uniform(20, 50))
    grain = 0.5 + 0.5 * np.sin((y + warp) * freq)
    base = rng.uniform([120, 80, 40], [190, 140, 90])
    img = base[None, None, :] * (0.75 + 0.25 * grain[..., None])
    for _ in range(int(rng.integers(8, 16))):
        cx, cy = (int(v) for v in rng.integers(0, size, 2))
        cv2.ellipse(img, (cx, cy), (int(rng.integers(4, 14)), int(rng.integers(2, 6))), float(rng.uniform(0, 180)),
                    0, 360, tuple(float(v) for v in base * 0.5), -1)
    img += rng.normal(0, 5, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)
