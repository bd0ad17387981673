"""Input validation shared by the metric blocks (private)."""

from __future__ import annotations

import numpy as np


def as_array(x: np.ndarray, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """Float array with the given shape; ``None`` entries match any length."""
    a = np.asarray(x, dtype=float)
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return a


def same_shape(a: np.ndarray, b: np.ndarray, names: str) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{names} must have the same shape, got {a.shape} and {b.shape}")


def frame_mask(mask: np.ndarray | None, n: int, name: str) -> np.ndarray:
    """(n,) bool mask; None means every frame."""
    if mask is None:
        return np.ones(n, dtype=bool)
    m = np.asarray(mask)
    if m.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {m.shape}")
    if m.dtype != bool:
        raise ValueError(f"{name} must be a bool array, got dtype {m.dtype}")
    return m


def finite_frames(x: np.ndarray) -> np.ndarray:
    """(T,) bool: frames whose every entry is finite (x has shape (T, ...))."""
    return np.isfinite(x.reshape(x.shape[0], -1)).all(axis=1)


def mean_or_none(x: np.ndarray) -> float | None:
    """Mean of a 1-D array, None when it is empty (an undefined mean, JSON null)."""
    return float(np.mean(x)) if x.size else None
