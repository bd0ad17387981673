"""Typed configuration of the `quality` stage (conf/quality/default.yaml holds the defaults; units there).

The paper (appendix "Details of Online Ego Data Quality Assessment") fixes the formulas but gives no numbers for
delta_max, epsilon_g, epsilon_Delta, lambda, alpha, beta, gamma or the decision thresholds; the defaults here are
this project's, chosen so that the repairs the contact-optimization appendix allows (finger displacements of
~15-20 mm, a 0.5 mm contact gap) are inside the budget. Every number is a config key.
"""

from __future__ import annotations

from dataclasses import dataclass, field


def _positive(where: str, **values: float) -> None:
    for name, value in values.items():
        if not value > 0:
            raise ValueError(f"{where}.{name} must be > 0, got {value}")


def _non_negative(where: str, **values: float) -> None:
    for name, value in values.items():
        if not value >= 0:
            raise ValueError(f"{where}.{name} must be >= 0, got {value}")


@dataclass(frozen=True)
class ProjectionConfig:
    """The bounded projection x* = argmin E_contact + E_pen + E_temp + lambda ||x - x0||^2, ||Delta H^f|| <= delta_max,
    O_t = O_t^0 (object trajectory fixed)."""

    delta_max: float = 0.025        # metres: bound on each finger's correction ||Delta H_t^f||
    target_gap: float = 0.0005      # metres: E_contact pulls a floating pad to this gap (the contact appendix's 0.5 mm)
    penetration_tolerance: float = 0.002  # metres: E_pen acts on vertices deeper than this (light contact allowed)
    lam: float = 0.05               # lambda, weight of ||x - x0||^2 (per m^2, relative to the unit contact weight)
    contact_weight: float = 1.0
    penetration_weight: float = 1.0
    temporal_weight: float = 0.5    # E_temp: sum_t ||Delta_t^f - Delta_{t-1}^f||^2
    iterations: int = 12            # Gauss-Newton / Jacobi sweeps, nearest points re-found each sweep

    def __post_init__(self) -> None:
        _positive("quality.projection", delta_max=self.delta_max, contact_weight=self.contact_weight)
        _non_negative("quality.projection", target_gap=self.target_gap, lam=self.lam,
                      penetration_tolerance=self.penetration_tolerance, penetration_weight=self.penetration_weight,
                      temporal_weight=self.temporal_weight)
        if self.iterations < 1:
            raise ValueError(f"quality.projection.iterations must be >= 1, got {self.iterations}")


@dataclass(frozen=True)
class RecoverabilityConfig:
    eps_gap: float = 0.003          # epsilon_g, metres: a pad median gap below this after projection is contact
    eps_delta: float = 0.02         # epsilon_Delta, metres: a correction at least this large does not count
    candidate_gap: float = 0.04     # metres: besides the thumb and the opposing finger, a finger is a candidate when
                                    # its median pad gap over the window is below this
    penetration_vertices: int = 20  # per frame, the residual penetration is the depth of the k-th deepest vertex

    def __post_init__(self) -> None:
        _positive("quality.recoverability", eps_gap=self.eps_gap, eps_delta=self.eps_delta,
                  candidate_gap=self.candidate_gap)
        if self.penetration_vertices < 1:
            raise ValueError(f"quality.recoverability.penetration_vertices must be >= 1, got {self.penetration_vertices}")


@dataclass(frozen=True)
class WindowConfig:
    """The active manipulation window W: frames where the object moves, padded."""

    min_speed: float = 0.04          # m/s, object centroid speed that counts as motion
    min_angular_speed: float = 20.0  # deg/s
    span_frames: int = 3             # speeds from poses +-span frames apart (robust to tracking jitter)
    min_motion_frames: int = 4       # shorter runs of motion are jitter
    pad_frames: int = 3              # W = the motion frames dilated by this many frames each side
    near_gap: float = 0.02           # metres: without any object motion, W = frames with a pad this close

    def __post_init__(self) -> None:
        _positive("quality.window", min_speed=self.min_speed, min_angular_speed=self.min_angular_speed,
                  near_gap=self.near_gap)
        for name in ("span_frames", "min_motion_frames"):
            if getattr(self, name) < 1:
                raise ValueError(f"quality.window.{name} must be >= 1, got {getattr(self, name)}")
        if self.pad_frames < 0:
            raise ValueError(f"quality.window.pad_frames must be >= 0, got {self.pad_frames}")


@dataclass(frozen=True)
class TrackingConfig:
    """Severe object tracking failure, per frame, from the tracker's status, residuals and the pose trajectory."""

    max_residual_mm: float = 5.0     # dense residual above this: the pose does not explain the observation
    min_inlier_ratio: float = 0.3    # observed frames below this
    max_speed: float = 1.5           # m/s: a faster object centroid step between consecutive frames is a jump
    max_angular_speed: float = 900.0  # deg/s
    max_interpolated_frames: int = 15  # a longer run of interpolated (unobserved) poses counts as failed

    def __post_init__(self) -> None:
        _positive("quality.tracking", max_residual_mm=self.max_residual_mm, max_speed=self.max_speed,
                  max_angular_speed=self.max_angular_speed)
        if not 0 <= self.min_inlier_ratio <= 1:
            raise ValueError(f"quality.tracking.min_inlier_ratio must lie in [0, 1], got {self.min_inlier_ratio}")
        if self.max_interpolated_frames < 0:
            raise ValueError("quality.tracking.max_interpolated_frames must be >= 0")


@dataclass(frozen=True)
class ArticulationConfig:
    """Implausible hand articulation, per frame, from the joints (index..little; the thumb is not checked)."""

    flexion_min_deg: tuple[float, ...] = (-45.0, -30.0, -35.0)  # MCP, PIP, DIP: more hyperextension is implausible
    flexion_max_deg: tuple[float, ...] = (120.0, 170.0, 130.0)  # MCP, PIP, DIP
    abduction_max_deg: float = 35.0  # |MCP sideways angle| against the metacarpal
    lateral_max_deg: float = 30.0    # |PIP, DIP sideways bend| (hinge joints)
    bone_length_tolerance: float = 0.25  # relative change of a bone's length from its sequence median

    def __post_init__(self) -> None:
        if len(self.flexion_min_deg) != 3 or len(self.flexion_max_deg) != 3:
            raise ValueError("quality.articulation.flexion_min_deg and flexion_max_deg need 3 values (MCP, PIP, DIP)")
        if any(lo >= hi for lo, hi in zip(self.flexion_min_deg, self.flexion_max_deg)):
            raise ValueError("quality.articulation: each flexion_min_deg must be below its flexion_max_deg")
        _positive("quality.articulation", abduction_max_deg=self.abduction_max_deg,
                  lateral_max_deg=self.lateral_max_deg, bone_length_tolerance=self.bone_length_tolerance)


@dataclass(frozen=True)
class ScoreConfig:
    """Q = exp(-alpha R_after - beta B_repair - gamma U_unresolved) and the collection decision."""

    alpha: float = 0.5
    beta: float = 1.0
    gamma: float = 6.0
    residual_scale: float = 0.005   # metres: R_after is the residual gap + penetration in units of this
    accept_score: float = 0.55      # Q >= this: accept
    repair_score: float = 0.3       # Q >= this: repairable (accept after repair); below: recapture

    def __post_init__(self) -> None:
        _non_negative("quality.score", alpha=self.alpha, beta=self.beta, gamma=self.gamma)
        _positive("quality.score", residual_scale=self.residual_scale)
        if not 0 <= self.repair_score <= self.accept_score <= 1:
            raise ValueError("quality.score: need 0 <= repair_score <= accept_score <= 1, got "
                             f"{self.repair_score} and {self.accept_score}")


@dataclass(frozen=True)
class QualityConfig:
    projection: ProjectionConfig = field(default_factory=ProjectionConfig)
    recoverability: RecoverabilityConfig = field(default_factory=RecoverabilityConfig)
    window: WindowConfig = field(default_factory=WindowConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    articulation: ArticulationConfig = field(default_factory=ArticulationConfig)
    score: ScoreConfig = field(default_factory=ScoreConfig)
    contact_fraction: float = 0.1   # a pad's gap: mean signed distance of this fraction of its vertices nearest
                                    # the object (egoaero.contact.gaps.contact_statistic; as contact.contact_fraction)
    surface_samples: int = 20000    # object surface samples for the signed distance
    seed: int = 0                   # surface sampling seed (the report is deterministic for a seed)
    plots: bool = True              # write the PNG report next to quality.json

    def __post_init__(self) -> None:
        if not 0 < self.contact_fraction <= 1:
            raise ValueError(f"quality.contact_fraction must be in (0, 1], got {self.contact_fraction}")
        if self.surface_samples < 100:
            raise ValueError(f"quality.surface_samples must be >= 100, got {self.surface_samples}")
