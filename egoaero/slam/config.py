"""The `slam` section (conf/slam/default.yaml): ego-motion settings as typed sections, defaults in conf/ only."""

from __future__ import annotations

from dataclasses import dataclass

METHODS = ("visual_kiss", "kiss_icp")


@dataclass(frozen=True)
class StaticSceneConfig:
    """Which depth pixels count as the static background the camera is registered against."""

    min_range: float = 0.3    # metres; a Kinect-class sensor reads nothing useful nearer
    max_range: float = 4.0    # metres; beyond, depth noise (~ z^2) swamps the motion of one frame
    stride: int = 4           # px: every stride-th pixel of each stride-th row is back-projected for ICP
    mask_dilate_px: int = 9   # the hand and object masks grow by this much: their edges carry mixed depth
    min_points: int = 500     # a scan with fewer static points (view blocked) is not registered: the frame is lost


@dataclass(frozen=True)
class GateConfig:
    """The pose-jump gate: a head does not move further than this between frames; a pose that does is rejected
    (a forearm filling the view can give a consistent but wrong rigid motion)."""

    max_step_m: float = 0.03     # metres per frame since the last placed frame
    max_step_deg: float = 5.0    # degrees per frame since the last placed frame


@dataclass(frozen=True)
class KissConfig:
    """KISS-ICP (kiss-icp package) tuned for a head-mounted RGB-D camera, not a LiDAR (see FACTS.md)."""

    voxel_size: float = 0.02          # metres; the local map keeps max_points_per_voxel points per voxel
    max_points_per_voxel: int = 20
    initial_threshold: float = 0.05   # metres; LiDAR default 2 m
    min_motion_th: float = 0.002      # metres; LiDAR default 0.1 m: a head step is a few mm
    max_iterations: int = 100
    convergence: float = 1e-4


@dataclass(frozen=True)
class VisualConfig:
    """Visual keyframe odometry: 2D features on the static background, lifted with depth, matched to the
    current keyframe, 3-point RANSAC (egoaero.object.coarse.ransac_pose)."""

    features: str = "orb"             # orb | sift
    max_features: int = 1500
    sift_contrast: float = 0.01       # OpenCV's 0.04 finds too few corners on low-contrast surfaces (wood, walls)
    ratio: float = 0.8
    ransac_iterations: int = 500
    inlier_mm: float = 10.0           # depth noise at 1-2 m is several mm
    normal_deg: float = 45.0
    min_inliers: int = 15             # fewer: the visual pose is not trusted and KISS-ICP decides
    min_inlier_fraction: float = 0.15 # of the matches; repetitive texture (wood grain) mismatches many
    keyframe_inliers: int = 40        # fewer inliers against the keyframe: this frame becomes the keyframe ...
    keyframe_min_inliers: int = 25    # ... unless its own pose rests on fewer than this (a weak pose would anchor
                                      # every later frame)
    relocalize_frames: int = 10       # after this many ICP-only frames the old keyframe is given up ...
    keyframe_pool: int = 8            # ... but the last visually placed keyframes are tried first until one
                                      # places a frame again
    bridge_icp_frames: int = 15       # offline: ICP stretches up to this long between visual frames are bridged
    normal_step_px: int = 3
    seed: int = 0


@dataclass(frozen=True)
class TableConfig:
    """Table plane: RANSAC on the static background of the first frames (egoaero.geometry.plane.fit_plane)."""

    frames: int = 5               # first frames whose static points are pooled (world frame)
    near_object: float = 0.4      # metres; fit to background points this close to the object when it is masked
    inlier_mm: float = 8.0
    trials: int = 300
    max_points: int = 20000


@dataclass(frozen=True)
class SlamConfig:
    method: str = "visual_kiss"   # visual_kiss | kiss_icp (the KISS-ICP-only baseline)
    scene: StaticSceneConfig = StaticSceneConfig()
    gate: GateConfig = GateConfig()
    kiss: KissConfig = KissConfig()
    visual: VisualConfig = VisualConfig()
    table: TableConfig = TableConfig()

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"slam.method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.visual.features not in ("sift", "orb"):
            raise ValueError(f"slam.visual.features must be sift or orb, got {self.visual.features!r}")
        if self.scene.stride < 1:
            raise ValueError(f"slam.scene.stride must be >= 1, got {self.scene.stride}")
        if not 0 < self.scene.min_range < self.scene.max_range:
            raise ValueError("slam.scene: need 0 < min_range < max_range")
