"""The table the object stood on, as a support prior of the neural object field.

A camera never sees an object's underside while it rests on the table, so nothing in the views says where the
object ends below: a smooth field closes it with a bulge through the table. Every keyframe that shows the object
standing on a plane gives one fact instead: the object lies entirely on the camera's side of that plane.

Per keyframe, the plane is fitted (RANSAC) to the background pixels of its crop (neither object nor hand). Object
pixels on it or beyond it are the table, not the object (a mask that bleeds onto the table would otherwise put a
patch of table into the object): they are handed back to the background. The plane is kept as a support only when
most background points lie on it, the remaining object points are on the camera's side and its lowest points touch
it. A keyframe where the object is lifted or the background is no plane gives none.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from egoaero.geometry import se3
from egoaero.geometry.camera import backproject
from egoaero.geometry.plane import Plane, fit_plane
from egoaero.recon.neural_field import View


@dataclass(frozen=True)
class SupportConfig:
    """conf/recon/default.yaml `support`."""

    enabled: bool = True
    inlier_mm: float = 3.0          # RANSAC: a background point within this of the plane is on it
    min_points: int = 300           # background points with depth the crop needs
    min_inlier_share: float = 0.6   # of the background points: the crop's background is that plane
    contact_mm: float = 20.0        # the object's lowest observed points are within this of the plane
    max_points: int = 5000          # background points subsampled for the fit
    trials: int = 200
    seed: int = 0


def support_plane(view: View, cfg: SupportConfig) -> tuple[Plane | None, View]:
    """The plane the object stands on in this view, in the canonical object frame, its normal pointing into the
    table (points with positive signed distance are beyond it: outside the object), or None when there is none;
    and the view with the object pixels that lie on or beyond the table plane moved to the background."""
    hand = np.zeros_like(view.object_mask) if view.hand_mask is None else view.hand_mask
    background, _ = backproject(view.depth, view.K, ~view.object_mask & ~hand)
    if len(background) < cfg.min_points:
        return None, view
    if len(background) > cfg.max_points:
        background = background[np.random.default_rng(cfg.seed).choice(len(background), cfg.max_points,
                                                                       replace=False)]
    fitted = fit_plane(background, cfg.inlier_mm * 1e-3, cfg.trials, cfg.seed)
    if fitted is None or fitted[1].mean() < cfg.min_inlier_share:
        return None, view
    plane = fitted[0].facing_away_from(np.zeros(3))  # camera frame: the camera is on the free side
    obj, pixels = backproject(view.depth, view.K, view.object_mask)
    s = plane.signed_distance(obj)
    table = s > -cfg.inlier_mm * 1e-3
    if table.any():
        mask = view.object_mask.copy()
        mask[pixels[table, 0], pixels[table, 1]] = False
        view = dataclasses.replace(view, object_mask=mask)
    s = s[~table]
    if len(s) == 0 or np.percentile(s, 99) < -cfg.contact_mm * 1e-3:
        return None, view
    return plane.transformed(se3.inverse(view.pose)), view


def table_support(views: list[View], cfg: SupportConfig) -> tuple[list[Plane], list[View]]:
    """The support planes of all views that have one (canonical frame) and the views with table pixels removed
    from their object masks; no planes and the views unchanged when disabled."""
    if not cfg.enabled:
        return [], views
    planes, cleaned = [], []
    for v in views:
        plane, v = support_plane(v, cfg)
        cleaned.append(v)
        if plane is not None:
            planes.append(plane)
    return planes, cleaned
