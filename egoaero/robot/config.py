"""The `robot` section (conf/robot/default.yaml): which robot hand, and how the human hand is retargeted to it.
conf/ is where defaults live; the dataclass defaults mirror it for library users."""

from __future__ import annotations

from dataclasses import dataclass, field

from egoaero.robot.task import ObjectPhysics


@dataclass(frozen=True)
class RetargetConfig:
    """Position retargeting of the finger joints (metres, radians)."""

    tip_weight: float = 1.0           # weight of each fingertip residual
    keypoint_weight: float = 0.5      # weight of each intermediate keypoint residual (thumb MCP/IP, finger PIPs)
    temporal_weight: float = 0.02     # lambda_t of sum_t ||q_t - q_{t-1}||^2 (per rad^2, against m^2 residuals)
    damping: float = 1e-4             # Levenberg-Marquardt damping of the 6x6 normal equations
    iterations: int = 80              # Gauss-Newton sweeps over all frames at once
    smoothing_window: int = 5         # frames, triangular kernel of the sequence-level pass (1 = off)
    limit_tolerance: float = 1e-3     # radians: a joint this close to a limit, pushed outward, is "out of range"
    wrist_position_weight: float = 0.05   # per m^2: the root's pull toward the palm-aligned pose (4.5 cm costs as
                                          # much as one fingertip 1 cm off)
    wrist_rotation_weight: float = 0.0005  # per rad^2 (0.45 rad costs as much as one fingertip 1 cm off)
    grasp: bool = False               # fingertips in contact pressed into the object, the rest of the hand kept out
    contact_weight: float = 4.0       # fingertip weight multiplier of the fingers in contact (grasp targets)
    contact_squeeze: float = 0.006    # metres: in-contact fingertip targets lie this far inside the object surface
    clearance: float = 0.002          # metres: the hand's other collision surfaces stay this far outside the object
    clearance_weight: float = 1.0     # weight of each hull point's clearance residual (0 = off)
    clearance_points: int = 48        # points sampled on each link's convex hull

    def __post_init__(self) -> None:
        for name in ("tip_weight", "keypoint_weight", "temporal_weight", "damping", "wrist_position_weight",
                     "wrist_rotation_weight", "contact_weight", "contact_squeeze", "clearance", "clearance_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"robot.retarget.{name} must be >= 0, got {getattr(self, name)}")
        if self.tip_weight <= 0:
            raise ValueError("robot.retarget.tip_weight must be > 0")
        if self.clearance_points < 1:
            raise ValueError(f"robot.retarget.clearance_points must be >= 1, got {self.clearance_points}")
        if self.iterations < 1:
            raise ValueError(f"robot.retarget.iterations must be >= 1, got {self.iterations}")
        if self.smoothing_window < 1 or self.smoothing_window % 2 == 0:
            raise ValueError(f"robot.retarget.smoothing_window must be odd and >= 1, got {self.smoothing_window}")


@dataclass(frozen=True)
class TaskConfig:
    """What build_task derives from the contact report."""

    contact_tolerance: float = 0.002  # metres: a finger whose gap after contact optimization is below this touches
    contact_bridge: int = 4           # frames: shorter breaks in a finger's contact are bridged
    min_contact_frames: int = 3       # frames: shorter contact runs are dropped

    def __post_init__(self) -> None:
        if not self.contact_tolerance > 0:
            raise ValueError(f"robot.task.contact_tolerance must be > 0 metres, got {self.contact_tolerance}")
        if self.contact_bridge < 0 or self.min_contact_frames < 1:
            raise ValueError("robot.task.contact_bridge must be >= 0 and min_contact_frames >= 1")


@dataclass(frozen=True)
class RewardConfig:
    """The paper's reward terms (appendix "Reward Definitions for Two-stage Policy Learning"); lambdas per m^2,
    per rad^2, per (m/s)^2; the paper gives the forms, not the numbers: these are this project's."""

    w_wrist: float = 0.4
    w_finger: float = 0.5
    w_smooth: float = 0.1
    lambda_p: float = 400.0          # wrist position (5 cm -> exp(-1))
    lambda_R: float = 4.0            # wrist rotation (0.5 rad -> exp(-1))
    lambda_v: float = 1.0            # wrist velocity
    lambda_k: float = 1000.0         # each keypoint (3.2 cm -> exp(-1))
    lambda_a: float = 0.1            # action change
    lambda_tau: float = 0.01         # |torque * joint velocity|_1, W
    eta_I: float = 0.4
    eta_o: float = 0.4
    eta_c: float = 0.15
    eta_res: float = 0.05
    mu_p: float = 400.0              # object position
    mu_R: float = 4.0                # object rotation
    mu_v: float = 1.0                # object velocity
    mu_d: float = 10000.0            # finger-surface distance (1 cm -> exp(-1))
    mu_F: float = 0.5                # contact force, per N
    mu_res: float = 1.0              # residual action


@dataclass(frozen=True)
class EnvConfig:
    """The ManiSkill task (egoaero.robot.env.EgoAeroTrackEnv): timing, perturbations, observations, termination."""

    sim_backend: str = "physx_cpu"    # physx_cuda with many envs on a GPU
    substeps: int = 4                 # simulation steps per control step (control runs at the demo's frame rate)
    contact_offset: float = 0.005     # metres, PhysX contact generation distance (ManiSkill's 0.02 doubles step time
                                      # with a hand near a table and a 16-part object)
    solver_position_iterations: int = 15
    max_depenetration_velocity: float = 0.3  # m/s, how fast PhysX separates overlapping hand and object
    velocity_feedforward: bool = True  # drive velocity targets = the joint targets' rate of change (no PD lag)
    future_frames: int = 3            # reference frames ahead in the observation
    object_position_noise: float = 0.005   # metres, uniform in x and y at reset (rollout seeds)
    object_yaw_noise_deg: float = 5.0      # degrees, uniform about z at reset
    friction_range: tuple[float, ...] = (0.7, 1.2)  # the object's static friction drawn per episode (dynamic: x0.8)
    shape_points: int = 128           # the object shape code: distances from this many fixed basis points (BPS)
    shape_radius: float = 0.15        # metres, radius of the ball the basis points are drawn in
    max_object_position_error: float = 0.08   # metres: terminate when the object strays this far from its reference
    max_object_rotation_error_deg: float = 60.0
    max_hand_error: float = 0.12      # metres, mean fingertip distance to the human's
    max_penetration: float = 0.015    # metres, a robot keypoint this deep in the object outside reference contact
    rewards: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        if self.sim_backend not in ("physx_cpu", "physx_cuda", "cpu", "gpu", "auto"):
            raise ValueError(f"robot.env.sim_backend must be physx_cpu or physx_cuda, got '{self.sim_backend}'")
        if self.substeps < 1 or self.future_frames < 1 or self.shape_points < 1:
            raise ValueError("robot.env.substeps, future_frames and shape_points must be >= 1")
        if len(self.friction_range) != 2 or not 0 < self.friction_range[0] <= self.friction_range[1]:
            raise ValueError(f"robot.env.friction_range must be [low, high] with 0 < low <= high, "
                             f"got {list(self.friction_range)}")


@dataclass(frozen=True)
class RobotConfig:
    hand: str = "auto"                # inspire_right | inspire_left | auto (the demo's hand side)
    retarget: RetargetConfig = field(default_factory=RetargetConfig)
    object: ObjectPhysics = field(default_factory=ObjectPhysics)
    task: TaskConfig = field(default_factory=TaskConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
