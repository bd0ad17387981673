"""The ICP peer as issue 3 names it, on Open3D (`tracker.method=icp_open3d`, the optional extra `.[open3d]`).

Point-to-plane ICP frame-to-model with Open3D's `registration_icp`: every frame's object points (all valid pixels,
voxel-downsampled) are aligned to one accumulated model (canonical frame) from a constant-velocity prediction, with
plain nearest-neighbour pairs within `max_correspondence` and no robust weights; accepted frames grow the model,
whose normals are re-estimated by PCA. No features, no memory, no re-localization. egoaero's own `icp`
(egoaero.object.icp) is the same peer in numpy (with the frame's image-space normals only orienting the model's
PCA normals, and the model keeping the first point per voxel where Open3D re-averages it); this one is the library
implementation issue 3's ICP figures name, run on the same observations so the two can be compared frame for frame.

Frames: poses are object(canonical)-to-camera; the canonical frame is `canonical_pose` of the first usable frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from egoaero.config import ConfigError
from egoaero.geometry import se3
from egoaero.object.icp import ConstantVelocity, IcpConfig
from egoaero.object.observation import ObjectObservation, canonical_pose
from egoaero.object.result import FrameResult, TrackStatus

INSTALL = ("tracker.method=icp_open3d needs Open3D: pip install open3d==0.20.0 (on Debian also apt-get install "
           "libusb-1.0-0), or use tracker.method=icp")


def _open3d() -> Any:
    try:
        import open3d
    except ImportError as err:
        raise ConfigError(f"{INSTALL} ({err})") from None
    return open3d


class Open3dIcpTracker:
    """Frame-to-model point-to-plane ICP on Open3D, constant-velocity prediction; `track` once per frame, in order.
    Memory is bounded by the model: one point per `model_voxel` of the object's seen surface."""

    def __init__(self, cfg: IcpConfig) -> None:
        self.o3d = _open3d()
        self.cfg = cfg
        self.model: Any = None                           # open3d PointCloud, canonical frame
        self.motion = ConstantVelocity()
        reg = self.o3d.pipelines.registration
        self._estimation = reg.TransformationEstimationPointToPlane()
        self._criteria = reg.ICPConvergenceCriteria(max_iteration=cfg.iterations)

    def _cloud(self, points: np.ndarray) -> Any:
        """(N,3) camera-frame points as a voxel-downsampled cloud with PCA normals (their sign does not matter to a
        point-to-plane residual)."""
        o3d = self.o3d
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).voxel_down_sample(self.cfg.model_voxel)
        self._normals(cloud)
        return cloud

    def _normals(self, cloud: Any) -> None:
        cloud.estimate_normals(self.o3d.geometry.KDTreeSearchParamHybrid(radius=self.cfg.pca_normal_radius,
                                                                         max_nn=30))

    def track(self, obs: ObjectObservation) -> FrameResult:
        """INITIALIZED on the first usable frame, then TRACKED; LOST for an empty or tiny observation; REJECTED (no
        pose, state unchanged) when less than min_inlier_ratio of the frame's points find a model point."""
        cfg = self.cfg
        if obs.empty or obs.sample.size < cfg.min_points:
            return FrameResult(None, TrackStatus.LOST)
        cloud = self._cloud(obs.points[obs.valid].astype(float))
        if len(cloud.points) < cfg.min_points:
            return FrameResult(None, TrackStatus.LOST)
        if self.model is None:
            T = canonical_pose(obs)
            self._accept(obs.index, T, cloud)
            return FrameResult(T.copy(), TrackStatus.INITIALIZED, 0.0, 1.0, 1.0)
        # Open3D aligns the source (the frame, camera) onto the target (the model, canonical): canonical-from-camera.
        fit = self.o3d.pipelines.registration.registration_icp(
            cloud, self.model, cfg.max_correspondence, se3.inverse(self.motion.predict(obs.index)), self._estimation,
            self._criteria)
        residual_mm = 1e3 * float(fit.inlier_rmse)
        if fit.fitness < cfg.min_inlier_ratio:
            return FrameResult(None, TrackStatus.REJECTED, residual_mm, float(fit.fitness), 0.0)
        T = se3.inverse(np.asarray(fit.transformation))
        T = self._accept(obs.index, T, cloud)
        return FrameResult(T.copy(), TrackStatus.TRACKED, residual_mm, float(fit.fitness), float(fit.fitness))

    def _accept(self, index: int, T: np.ndarray, cloud: Any) -> np.ndarray:
        """Record the accepted pose (returned orthonormalized) and grow the model with the frame's cloud."""
        T = self.motion.accept(index, T)
        if self.model is not None and len(self.model.points) >= self.cfg.max_model_points:
            return T  # the model stops growing (bounded memory and ICP cost)
        seen = self.o3d.geometry.PointCloud(cloud).transform(se3.inverse(T))
        self.model = seen if self.model is None else (self.model + seen).voxel_down_sample(self.cfg.model_voxel)
        self._normals(self.model)
        return T
