"""The `robot` section (conf/robot/default.yaml): which robot hand, and how the human hand is retargeted to it.
conf/ is where defaults live; the dataclass defaults mirror it for library users."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class RetargetConfig:
    """Position retargeting of the finger joints (metres, radians)."""

    tip_weight: float = 1.0           # weight of each fingertip residual
    keypoint_weight: float = 0.5      # weight of each intermediate keypoint residual (thumb MCP/IP, finger PIPs)
    temporal_weight: float = 0.02     # lambda_t of sum_t ||q_t - q_{t-1}||^2 (per rad^2, against m^2 residuals)
    damping: float = 1e-4             # Levenberg-Marquardt damping of the 6x6 normal equations
    iterations: int = 25              # Gauss-Newton sweeps over all frames at once
    smoothing_window: int = 5         # frames, triangular kernel of the sequence-level pass (1 = off)
    limit_tolerance: float = 1e-3     # radians: a joint this close to a limit, pushed outward, is "out of range"

    def __post_init__(self) -> None:
        for name in ("tip_weight", "keypoint_weight", "temporal_weight", "damping"):
            if getattr(self, name) < 0:
                raise ValueError(f"robot.retarget.{name} must be >= 0, got {getattr(self, name)}")
        if self.tip_weight <= 0:
            raise ValueError("robot.retarget.tip_weight must be > 0")
        if self.iterations < 1:
            raise ValueError(f"robot.retarget.iterations must be >= 1, got {self.iterations}")
        if self.smoothing_window < 1 or self.smoothing_window % 2 == 0:
            raise ValueError(f"robot.retarget.smoothing_window must be odd and >= 1, got {self.smoothing_window}")


@dataclass(frozen=True)
class RobotConfig:
    hand: str = "auto"                # inspire_right | inspire_left | auto (the demo's hand side)
    retarget: RetargetConfig = field(default_factory=RetargetConfig)
