"""Planes n^T x + d = 0 (unit n) fitted robustly to 3-D points: the table an object stands on, the support of the
table frame.

RANSAC is scikit-image's (skimage.measure.ransac); only the plane model it samples is defined here, because
scikit-image ships line and circle models but none for a plane in 3-D.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from skimage.measure import ransac


@dataclass(frozen=True)
class Plane:
    """n^T x + d = 0 in the points' frame, metres.

    Attributes:
        normal: (3,) unit normal.
        offset: d, metres.
    """

    normal: np.ndarray
    offset: float

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(N,3) points -> (N,) n^T x + d, metres (positive on the normal's side)."""
        return np.asarray(points, float) @ self.normal + self.offset

    def facing_away_from(self, point: np.ndarray) -> Plane:
        """The same plane with its normal pointing away from `point` (3,): `point` reads negative."""
        return self if float(self.signed_distance(point[None])[0]) <= 0 else Plane(-self.normal, -self.offset)

    def transformed(self, T: np.ndarray) -> Plane:
        """The plane in frame b, given T (4,4) taking this frame's points to frame b's: x_b = R x + t."""
        R, t = T[:3, :3], T[:3, 3]
        n = R @ self.normal
        return Plane(n, float(self.offset - n @ t))


class _PlaneModel:
    """The RANSAC model: least-squares plane of the sample (SVD), residual = |distance|."""

    def __init__(self, plane: Plane | None = None) -> None:
        self.plane = plane

    @classmethod
    def from_estimate(cls, points: np.ndarray) -> _PlaneModel:
        centre = points.mean(axis=0)
        _, s, vt = np.linalg.svd(points - centre, full_matrices=False)
        if len(points) < 3 or s[1] < 1e-9:  # collinear sample: no plane
            return cls(None)
        n = vt[2]
        return cls(Plane(n, float(-n @ centre)))

    def __bool__(self) -> bool:
        return self.plane is not None

    def residuals(self, points: np.ndarray) -> np.ndarray:
        assert self.plane is not None
        return np.abs(self.plane.signed_distance(points))


def fit_plane(points: np.ndarray, threshold: float, trials: int = 200,
              seed: int = 0) -> tuple[Plane, np.ndarray] | None:
    """The plane most of `points` (N,3), metres, lie on within `threshold` metres, refitted to its inliers.

    Returns:
        (plane, inliers (N,) bool), or None with fewer than 3 points or no consensus.
    """
    points = np.asarray(points, float).reshape(-1, 3)
    if len(points) < 3:
        return None
    with warnings.catch_warnings():  # "no inliers found" is an answer here (None), not a warning
        warnings.simplefilter("ignore", UserWarning)
        model, inliers = ransac(points, _PlaneModel, min_samples=3, residual_threshold=threshold,
                                max_trials=trials, rng=np.random.default_rng(seed))
    if model is None or not model or inliers is None:
        return None
    return model.plane, np.asarray(inliers, bool)
