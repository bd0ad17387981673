"""KISS-ICP (kiss-icp package) as a registration back end for RGB-D scans.

We use its parts (voxel-hash local map, adaptive threshold, robust point-to-point ICP) rather than `KissICP`
itself because the initial guess must be able to come from the visual odometry, and an RGB-D frame has no
per-point timestamps to deskew with.
"""

from __future__ import annotations

import numpy as np
from kiss_icp.config import KISSConfig
from kiss_icp.mapping import get_voxel_hash_map
from kiss_icp.registration import get_registration
from kiss_icp.threshold import get_threshold_estimator
from kiss_icp.voxelization import voxel_down_sample

from egoaero.geometry.se3 import inverse
from egoaero.slam.config import KissConfig, StaticSceneConfig


def kiss_config(kiss: KissConfig, scene: StaticSceneConfig) -> KISSConfig:
    cfg = KISSConfig()
    cfg.data.deskew = False  # a depth frame is one instant
    cfg.data.min_range, cfg.data.max_range = scene.min_range, scene.max_range
    cfg.mapping.voxel_size = kiss.voxel_size  # the Python API does not derive it (FACTS.md)
    cfg.mapping.max_points_per_voxel = kiss.max_points_per_voxel
    cfg.adaptive_threshold.initial_threshold = kiss.initial_threshold
    cfg.adaptive_threshold.min_motion_th = kiss.min_motion_th
    cfg.registration.max_num_iterations = kiss.max_iterations
    cfg.registration.convergence_criterion = kiss.convergence
    # One thread: TBB's parallel reduction sums in a scheduling-dependent order, and its last-bit differences
    # flip per-frame thresholds downstream (a contact frame of demo_box); same input, same poses.
    cfg.registration.max_num_threads = 1
    return cfg


class KissOdometry:
    """Scan-to-local-map registration. Poses are camera-to-world (world = the first camera), metres."""

    def __init__(self, kiss: KissConfig, scene: StaticSceneConfig) -> None:
        self.config = kiss_config(kiss, scene)
        self.voxel_size = kiss.voxel_size
        self.threshold = get_threshold_estimator(self.config)
        self.registration = get_registration(self.config)
        self.local_map = get_voxel_hash_map(self.config)
        self.last_pose = np.eye(4)
        self.last_delta = np.eye(4)

    def prediction(self) -> np.ndarray:
        """(4,4) constant-velocity guess for the next camera-to-world pose."""
        return self.last_pose @ self.last_delta

    def register(self, scan: np.ndarray, initial_guess: np.ndarray | None = None, commit: bool = True) -> np.ndarray:
        """(4,4) camera-to-world pose of the (N,3) camera-frame scan, aligned to the local map from the guess
        (constant velocity when None). With commit, the map and motion model take it (see `accept`)."""
        guess = self.prediction() if initial_guess is None else initial_guess
        frame = voxel_down_sample(scan, self.voxel_size * 0.5)
        if self.local_map.empty() or len(frame) < 10:
            pose = guess
        else:
            source = voxel_down_sample(frame, self.voxel_size * 1.5)
            sigma = self.threshold.get_threshold()
            pose = self.registration.align_points_to_map(points=source, voxel_map=self.local_map,
                                                         initial_guess=guess, max_correspondance_distance=3 * sigma,
                                                         kernel=sigma)
        if commit:
            self.accept(scan, pose)
        return pose

    def integrate(self, frame: np.ndarray, pose: np.ndarray) -> None:
        """Adds the (N,3) camera-frame points at the camera-to-world pose to the map and moves the motion model."""
        if len(frame):
            self.local_map.update(frame, pose)
        self.last_delta = inverse(self.last_pose) @ pose
        self.last_pose = pose

    def accept(self, scan: np.ndarray, pose: np.ndarray) -> None:
        """Takes a pose found by another estimator: the map and the motion model follow it."""
        guess = self.prediction()
        if not self.local_map.empty():
            self.threshold.update_model_deviation(inverse(guess) @ pose)
        self.integrate(voxel_down_sample(scan, self.voxel_size * 0.5), pose)
