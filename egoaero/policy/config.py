"""The `policy` section (conf/policy/default.yaml): which policy is evaluated, its action bounds and the PPO
budget. conf/ is where defaults live; the dataclass defaults mirror it for library users."""

from __future__ import annotations

from dataclasses import dataclass, field

POLICY_KINDS = ("replay", "tracking", "residual")


@dataclass(frozen=True)
class CorrectionBounds:
    """Stage I actions are corrections in [-1, 1] scaled by these bounds around the retargeted joint targets."""

    root_position: float = 0.02   # metres, the floating base's x/y/z targets
    root_rotation: float = 0.15   # radians, the floating base's three rotation targets
    joints: float = 0.25          # radians, the wrist and the driven finger joints

    def __post_init__(self) -> None:
        if min(self.root_position, self.root_rotation, self.joints) < 0:
            raise ValueError("policy.tracking.bounds must be >= 0")


@dataclass(frozen=True)
class LearningStage:
    """One learning stage: stage I, hand trajectory tracking pi_I(a^I | s^I), or stage II, the object-contact
    residual pi_R(Delta a^R | s^R, a^I) on the frozen pi_I (egoaero.policy.actions)."""

    bounds: CorrectionBounds = field(default_factory=CorrectionBounds)
    random_start: bool = True     # reference-state initialization at random phases of the clip while training


def _residual_default() -> LearningStage:
    return LearningStage(bounds=CorrectionBounds(root_position=0.015, root_rotation=0.1, joints=0.3))


@dataclass(frozen=True)
class PPOConfig:
    """Proximal policy optimisation (egoaero.policy.ppo); steps count control steps summed over the envs."""

    num_envs: int = 8             # physx_cpu: one env per process; physx_cuda: envs in one batched process
    total_steps: int = 120_000
    rollout_steps: int = 50       # per env and iteration; every iteration starts from fresh seeded resets
    epochs: int = 5
    minibatches: int = 4
    learning_rate: float = 0.0003
    gamma: float = 0.95
    gae_lambda: float = 0.95
    clip_coef: float = 0.2
    value_coef: float = 0.5
    entropy_coef: float = 0.0
    max_grad_norm: float = 0.5
    target_kl: float = 0.05       # stop an iteration's epochs early beyond this approximate KL (0 = never)
    hidden: tuple[int, ...] = (256, 256)
    init_log_std: float = -1.0    # initial exploration: std = e^-1 of the correction bound
    checkpoint_every: int = 5     # iterations between resumable checkpoints
    torch_threads: int = 1        # learner threads (the env processes take the other cores)
    device: str = "cpu"           # torch device of the learner ("cuda" with physx_cuda)

    def __post_init__(self) -> None:
        if min(self.num_envs, self.total_steps, self.rollout_steps, self.epochs, self.minibatches) < 1:
            raise ValueError("policy.ppo.num_envs, total_steps, rollout_steps, epochs and minibatches must be >= 1")
        if (self.num_envs * self.rollout_steps) % self.minibatches:
            raise ValueError(f"policy.ppo.minibatches ({self.minibatches}) must divide num_envs x rollout_steps "
                             f"({self.num_envs * self.rollout_steps})")


VIDEO_BACKENDS = ("none", "cpu", "gpu")  # SAPIEN render backends for policy.video ("none": no video)


@dataclass(frozen=True)
class PolicyConfig:
    """The `policy` section: which policy evaluate rolls out, over how many seeds, and how it is trained."""

    kind: str = "replay"          # replay (retarget-only baseline) | tracking (stage I) | residual (stage I + II)
    seeds: int = 10
    seed: int = 0
    tracking: LearningStage = field(default_factory=LearningStage)
    residual: LearningStage = field(default_factory=_residual_default)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    video: str = "none"           # none | cpu | gpu: evaluate records its first rollout with this render backend

    def __post_init__(self) -> None:
        if self.video not in VIDEO_BACKENDS:
            raise ValueError(f"policy.video must be one of {', '.join(VIDEO_BACKENDS)}, got '{self.video}'")
        if self.kind not in POLICY_KINDS:
            raise ValueError(f"policy.kind must be one of {', '.join(POLICY_KINDS)}, got '{self.kind}'")
        if self.seeds < 1:
            raise ValueError(f"policy.seeds must be >= 1, got {self.seeds}")
