"""Exact Euclidean distance transforms of image masks."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt


def distance_to_mask(mask: np.ndarray) -> np.ndarray:
    """(h,w) float32 distance, pixels, from each pixel to the nearest True pixel of `mask` (h,w) bool; 0 on the
    mask. A mask without any True pixel gives `mask.size` everywhere (farther than any pixel can be).

    SciPy's exact transform rather than OpenCV's: cv2.distanceTransform with DIST_MASK_PRECISE (OpenCV 5.1)
    returns values differing by ~1e-7 px between identical calls and processes, which the tracker's Gauss-Newton
    iterations and TSDF fusion amplify into different tracks of the same sequence (same seed, other outputs).
    """
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return np.full(mask.shape, np.float32(mask.size))
    return distance_transform_edt(~mask).astype(np.float32)
