"""Imperfect given masks for `--hard`: ragged borders, hand pixels bleeding into the object mask, missed frames."""

from __future__ import annotations

import cv2
import numpy as np


def ragged(mask: np.ndarray, rng: np.random.Generator, amount: int) -> np.ndarray:
    """Randomly eroded/dilated border (amount in pixels), like a segmenter's boundary errors."""
    if not mask.any() or amount <= 0:
        return mask
    m = mask.astype(np.uint8)
    k = np.ones((2 * amount + 1, 2 * amount + 1), np.uint8)
    grown, shrunk = cv2.dilate(m, k) > 0, cv2.erode(m, k) > 0
    h, w = mask.shape
    field = cv2.resize(rng.random((max(h // 8, 1), max(w // 8, 1))).astype(np.float32), (w, h),
                       interpolation=cv2.INTER_LINEAR)
    out = mask.copy()
    out[grown & (field > 0.62)] = True
    out[~shrunk & mask & (field < 0.38)] = False
    return out


def bleed_hand(object_mask: np.ndarray, hand_mask: np.ndarray, width: int) -> np.ndarray:
    """Add hand pixels within `width` pixels of the object mask (hand bleeding into the object mask)."""
    if not object_mask.any() or not hand_mask.any() or width <= 0:
        return object_mask
    near = cv2.dilate(object_mask.astype(np.uint8), np.ones((2 * width + 1, 2 * width + 1), np.uint8)) > 0
    return object_mask | (hand_mask & near)
