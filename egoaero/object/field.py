"""The object field: what the tracker and the reconstruction ask of the object's geometry.

The memory-pool pose graph's E_sdf term evaluates the field at observations mapped into the canonical object
frame, ``Omega(T_i^-1 p)``, and needs the value and its gradient there (the chain rule through the pose gives
the Jacobian). A TSDF volume (:mod:`egoaero.object.tsdf`) and a neural SDF both implement this protocol, so it
says only what both can answer.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np


class FieldSample(NamedTuple):
    """The field at N query points, all in the canonical object frame.

    A NamedTuple, so ``sdf, gradient, known = field.sdf_and_gradient(points)`` works. Every array is finite:
    where ``known`` is False the value and gradient are 0, so residual code can weight by ``known`` (or drop
    those rows) without a NaN reaching the solver.
    """

    sdf: np.ndarray       # (N,) float64 signed distance, metres, > 0 outside; 0 where not known
    gradient: np.ndarray  # (N,3) float64 d sdf / d point, metres per metre (about unit length near the surface)
    known: np.ndarray     # (N,) bool, the field has observed the neighbourhood of the point


@runtime_checkable
class ObjectField(Protocol):
    """A signed distance field of the object in its canonical frame (metres)."""

    @property
    def ready(self) -> bool:
        """True once the field has observed enough of the object to be used as a tracking constraint."""
        ...

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance at points.

        Args:
            points: (N,3) points in the canonical object frame, metres.

        Returns:
            (N,) float64 signed distance, metres, positive outside; NaN where the field knows nothing.
        """
        ...

    def sdf_and_gradient(self, points: np.ndarray) -> FieldSample:
        """Signed distance, its gradient with respect to the point, and where both are known.

        Args:
            points: (N,3) points in the canonical object frame, metres.

        Returns:
            FieldSample(sdf (N,), gradient (N,3), known (N,) bool); finite everywhere (zeros where not known).
        """
        ...
