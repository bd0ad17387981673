"""Typed configuration of the hand stage (conf/hand/default.yaml holds the defaults; egoaero.config.build reads it)."""

from __future__ import annotations

from dataclasses import dataclass, field

from egoaero.geometry.robust import KERNEL_NAMES

PROVIDERS: tuple[str, ...] = ("given", "hawor_file", "gt")


@dataclass(frozen=True)
class FitConfig:
    """OpenHand fitted to joints-only estimates.

    iterations: least-squares function evaluations per frame (at most, in units of full Jacobians).
    articulation_prior: metres of joint error that one radian of bone rotation costs; it picks the least-rotated
        articulation among those that fit the joints equally (bone twist is invisible to joints).
    """

    iterations: int = 30
    articulation_prior: float = 0.02

    def __post_init__(self) -> None:
        if self.iterations < 1:
            raise ValueError(f"fit.iterations must be >= 1, got {self.iterations}")
        if self.articulation_prior < 0:
            raise ValueError(f"fit.articulation_prior must be >= 0, got {self.articulation_prior}")


@dataclass(frozen=True)
class SmoothingConfig:
    """Robust temporal smoother of Delta p_t: window (frames, odd; 1 = per-frame values), outlier (metres from
    the window's median beyond which a frame's value is left out of the window's mean)."""

    window: int = 5
    outlier: float = 0.01

    def __post_init__(self) -> None:
        if self.window < 1 or self.window % 2 == 0:
            raise ValueError(f"smoothing.window must be an odd number >= 1, got {self.window}")
        if self.outlier <= 0:
            raise ValueError(f"smoothing.outlier must be > 0 metres, got {self.outlier}")


@dataclass(frozen=True)
class DepthCorrectionConfig:
    """The RGB-D global translation correction (see egoaero.hand.depth_correction for each key's role).

    window_px, zbuffer_px: pixels; facing_cos: cosine; front_tolerance, occlusion_margin, gate, kernel_scale,
    inlier_threshold: metres; min_inliers: vertices; iterations: re-association rounds.
    """

    enabled: bool = True
    window_px: int = 2
    facing_cos: float = 0.2
    front_tolerance: float = 0.006
    zbuffer_px: int = 2
    occlusion_margin: float = 0.015
    gate: float = 0.08
    kernel: str = "cauchy"
    kernel_scale: float = 0.004
    inlier_threshold: float = 0.01
    min_inliers: int = 40
    iterations: int = 4
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)

    def __post_init__(self) -> None:
        if self.kernel not in KERNEL_NAMES:
            raise ValueError(f"depth_correction.kernel must be one of {', '.join(KERNEL_NAMES)}, got {self.kernel!r}")
        for name in ("front_tolerance", "occlusion_margin", "gate", "kernel_scale", "inlier_threshold"):
            if getattr(self, name) <= 0:
                raise ValueError(f"depth_correction.{name} must be > 0 metres, got {getattr(self, name)}")
        for name in ("window_px", "zbuffer_px"):
            if getattr(self, name) < 0:
                raise ValueError(f"depth_correction.{name} must be >= 0 px, got {getattr(self, name)}")
        if not -1.0 <= self.facing_cos < 1.0:
            raise ValueError(f"depth_correction.facing_cos must be in [-1, 1), got {self.facing_cos}")
        if self.min_inliers < 1 or self.iterations < 1:
            raise ValueError("depth_correction.min_inliers and depth_correction.iterations must be >= 1")


@dataclass(frozen=True)
class HandConfig:
    """The `hand` section.

    provider: given | hawor_file | gt. hawor_file: path of the HaWoR npz (relative to the sequence folder or
    absolute). mano_model_path: MANO model file or folder ("" = none). flat_hand_mean: MANO poses are absolute.
    device: torch device for MANO. max_gap: frames; missing runs up to this long are interpolated.
    """

    provider: str = "given"
    hawor_file: str = "hand/hawor.npz"
    mano_model_path: str = ""
    flat_hand_mean: bool = True
    device: str = "cpu"
    max_gap: int = 8
    fit: FitConfig = field(default_factory=FitConfig)
    depth_correction: DepthCorrectionConfig = field(default_factory=DepthCorrectionConfig)

    def __post_init__(self) -> None:
        if self.provider not in PROVIDERS:
            raise ValueError(f"provider must be one of {', '.join(PROVIDERS)}, got {self.provider!r}")
        if self.max_gap < 0:
            raise ValueError(f"max_gap must be >= 0 frames, got {self.max_gap}")
