"""Robust kernels for M-estimation and their IRLS weights.

For a residual ``r`` and a scale ``c`` (same units as ``r``, e.g. metres for
point-to-plane residuals), each kernel gives a loss ``rho(r)`` with
``rho(r) ~ r^2 / 2`` near zero, and the IRLS weight ``w(r) = rho'(r) / r``
(so ``w(0) = 1``). Minimising ``sum rho(r_i)`` by iteratively reweighted least
squares solves ``sum w(r_i) r_i^2 / 2`` with the weights held fixed per step.

Kernels: ``l2`` (no down-weighting; scale unused), ``huber``, ``cauchy``
(Lorentzian) and ``tukey`` (biweight; zero weight beyond ``c``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Kernel = Callable[[np.ndarray, float], np.ndarray]


def _l2_rho(r: np.ndarray, c: float) -> np.ndarray:
    return 0.5 * r**2


def _l2_weight(r: np.ndarray, c: float) -> np.ndarray:
    return np.ones_like(r)


def _huber_rho(r: np.ndarray, c: float) -> np.ndarray:
    a = np.abs(r)
    return np.where(a <= c, 0.5 * r**2, c * (a - 0.5 * c))


def _huber_weight(r: np.ndarray, c: float) -> np.ndarray:
    a = np.abs(r)
    return np.where(a <= c, 1.0, c / np.maximum(a, c))


def _cauchy_rho(r: np.ndarray, c: float) -> np.ndarray:
    return 0.5 * c**2 * np.log1p((r / c) ** 2)


def _cauchy_weight(r: np.ndarray, c: float) -> np.ndarray:
    return 1.0 / (1.0 + (r / c) ** 2)


def _tukey_rho(r: np.ndarray, c: float) -> np.ndarray:
    u2 = np.minimum((r / c) ** 2, 1.0)
    return c**2 / 6.0 * (1.0 - (1.0 - u2) ** 3)


def _tukey_weight(r: np.ndarray, c: float) -> np.ndarray:
    u2 = (r / c) ** 2
    return np.where(u2 < 1.0, (1.0 - np.minimum(u2, 1.0)) ** 2, 0.0)


_KERNELS: dict[str, tuple[Kernel, Kernel]] = {
    "l2": (_l2_rho, _l2_weight),
    "huber": (_huber_rho, _huber_weight),
    "cauchy": (_cauchy_rho, _cauchy_weight),
    "tukey": (_tukey_rho, _tukey_weight),
}

KERNEL_NAMES: tuple[str, ...] = tuple(_KERNELS)


def _lookup(name: str, scale: float) -> tuple[Kernel, Kernel]:
    if name not in _KERNELS:
        raise ValueError(f"unknown robust kernel {name!r}; expected one of {KERNEL_NAMES}")
    if not (np.isfinite(scale) and scale > 0.0):
        raise ValueError(f"robust kernel scale must be a positive finite number, got {scale!r}")
    return _KERNELS[name]


def rho(r: np.ndarray, *, name: str, scale: float) -> np.ndarray:
    """Robust loss of residuals.

    Args:
        r: (...) residuals, any unit.
        name: one of :data:`KERNEL_NAMES`.
        scale: kernel scale ``c`` (> 0), same unit as ``r``.

    Returns:
        (...) losses, unit of ``r`` squared.
    """
    return _lookup(name, scale)[0](np.asarray(r, dtype=float), float(scale))


def weight(r: np.ndarray, *, name: str, scale: float) -> np.ndarray:
    """IRLS weights ``rho'(r) / r`` of residuals, in [0, 1] and 1 at r = 0.

    Args:
        r: (...) residuals, any unit.
        name: one of :data:`KERNEL_NAMES`.
        scale: kernel scale ``c`` (> 0), same unit as ``r``.

    Returns:
        (...) unitless weights.
    """
    return _lookup(name, scale)[1](np.asarray(r, dtype=float), float(scale))


@dataclass(frozen=True)
class RobustKernel:
    """A named robust kernel with its scale (same unit as the residuals it sees)."""

    name: str
    scale: float

    def __post_init__(self) -> None:
        _lookup(self.name, self.scale)

    def rho(self, r: np.ndarray) -> np.ndarray:
        """Loss (...) of residuals (...)."""
        return rho(r, name=self.name, scale=self.scale)

    def weight(self, r: np.ndarray) -> np.ndarray:
        """IRLS weights (...) of residuals (...)."""
        return weight(r, name=self.name, scale=self.scale)
