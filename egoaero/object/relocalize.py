"""Re-localisation hypotheses: poses a lost object may have reappeared at, for the pose graph to refine.

Feature matches to the memory pool re-localise a view the pool has seen. Without them the tracker tries poses its
object field can test: the last pose turned by fixed angles (an object turned while hidden, about a camera axis or
the table's normal), and the palm's
prediction for a grasped object with its translation searched: a hand estimate's rotation is good to a few degrees,
but the object's origin, a lever arm away from the palm, lands 2-5 cm off, wider than the dense terms' basin.
"""

from __future__ import annotations

import numpy as np

from egoaero.geometry import se3, so3
from egoaero.object.field import ObjectField


def turned(base: np.ndarray, centre: np.ndarray, turns_deg: tuple[float, ...], axes: np.ndarray
           ) -> list[np.ndarray]:
    """The (4,4) object-to-camera `base` pose turned about the (3,) camera-frame point `centre` (metres) by each
    of `turns_deg` (and its negative) about each of the (A,3) camera-frame unit `axes`; base itself is not among
    them."""
    poses = []
    for axis in axes:
        for deg in turns_deg:
            for sign in (1.0, -1.0):
                if sign < 0 and deg % 360 == 180:
                    continue  # +180 and -180 are the same turn
                R = so3.exp(axis * np.radians(sign * deg))
                poses.append(se3.make_pose(R, centre - R @ centre) @ base)
    return poses


def on_surface(field: ObjectField, points: np.ndarray, poses: list[np.ndarray], tol: float) -> np.ndarray:
    """(P,) share of the (N,3) camera-frame `points` (metres) that each (4,4) object-to-camera pose puts within
    `tol` metres of the field's surface; a point where the field knows nothing counts as off it."""
    shares = []
    for T in poses:
        inv = se3.inverse(T)
        shares.append(float(_near_surface(field, points @ inv[:3, :3].T + inv[:3, 3], tol).mean()))
    return np.array(shares)


def _near_surface(field: ObjectField, x: np.ndarray, tol: float) -> np.ndarray:
    """(N,) bool: the (N,3) object-frame points within `tol` metres of the field's surface (unknown: False)."""
    return np.abs(field.sdf(x)) < tol


def placed(field: ObjectField, points: np.ndarray, pose: np.ndarray, tol: float, reach: float,
           steps: tuple[float, ...]) -> np.ndarray:
    """The (4,4) object-to-camera `pose` with its rotation kept and its translation moved to where the field puts
    most of the (N,3) camera-frame `points` (metres) within `tol` of its surface.

    A grid search, coarse to fine: offsets up to `reach` metres in steps of steps[0], then up to each previous
    step around the best offset in the next step. Equal shares go to the smaller offset, so with a field that
    knows nothing there the pose stays where it was. A search and not the pose graph because the field's
    share of points on its surface has no gradient beyond a truncation distance from it."""
    R = pose[:3, :3]
    x0 = (points - pose[:3, 3]) @ R  # object-frame points at offset 0: an offset d moves them by -R^T d
    best = np.zeros(3)
    half = reach
    for step in steps:
        k = int(round(half / step))
        ticks = np.arange(-k, k + 1) * step
        offsets = np.stack(np.meshgrid(ticks, ticks, ticks, indexing="ij"), axis=-1).reshape(-1, 3) + best
        x = (x0[None] - (offsets @ R)[:, None]).reshape(-1, 3)
        share = _near_surface(field, x, tol).reshape(len(offsets), len(points)).mean(axis=1)
        best = offsets[np.lexsort((np.linalg.norm(offsets, axis=1), -share))[0]]
        half = step
    return se3.make_pose(R, pose[:3, 3] + best)
