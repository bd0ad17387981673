"""The exact distance transform the tracker's E_mask and TSDF free-space bound rest on."""

from __future__ import annotations

import numpy as np
import pytest

from egoaero.geometry.distance import distance_to_mask


def ragged_mask(seed: int) -> np.ndarray:
    """(90,120) bool: an L-shaped silhouette plus 5% speckles off it (a mask with hand bleed)."""
    rng = np.random.default_rng(seed)
    mask = np.zeros((90, 120), bool)
    mask[20:70, 30:45] = True
    mask[55:70, 30:90] = True
    mask[rng.random(mask.shape) < 0.05] = True
    return mask


def test_distance_is_exact_and_the_same_every_call():
    """OpenCV 5.1's DIST_MASK_PRECISE varied by ~1e-7 px between identical calls on masks like this one, which
    the tracker turned into different tracks of one sequence in two processes."""
    mask = ragged_mask(3)
    first = distance_to_mask(mask)
    assert first.dtype == np.float32 and first.shape == mask.shape
    for _ in range(30):
        assert np.array_equal(distance_to_mask(mask), first)
    on = np.argwhere(mask)
    for r, c in np.random.default_rng(4).integers(0, mask.shape, (40, 2)):
        assert first[r, c] == pytest.approx(np.sqrt(((on - [r, c]) ** 2).sum(axis=1).min()), abs=1e-5)
    assert np.all(first[mask] == 0)


def test_an_empty_mask_is_farther_than_any_pixel():
    d = distance_to_mask(np.zeros((4, 5), bool))
    assert np.all(d == 20) and d.dtype == np.float32
