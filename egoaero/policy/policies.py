"""The policies the evaluate stage rolls out (policy.kind):

    replay    the retarget-only baseline: the retargeted joint trajectory played open loop through the PD
              controllers (ManipTrans reports 4.6% SR for it on OakInk-V2); the peer every learned policy must beat
    tracking  stage I, pi_I from train_tracking: its mean correction around the retargeted reference
    residual  stage I + II: pi_I's correction plus pi_R's mean residual (train_residual)
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import torch

from egoaero.policy.actions import FrozenTracking, corrected_action, correction_scale, residual_action
from egoaero.policy.config import POLICY_KINDS


class Policy(Protocol):
    stage: str  # the env observations it needs: "tracking" (stage I) or "residual" (stage II)

    def act(self, env, obs) -> torch.Tensor:
        """(N,A) the pd_joint_pos action for the env's current state (env: the unwrapped EgoAeroTrack env)."""


class ReplayPolicy:
    """Open-loop replay of the retargeted reference: the joint targets of the next reference frame."""

    stage = "tracking"

    def act(self, env, obs) -> torch.Tensor:
        return env.reference_action(env.frame + 1)


class TrackingPolicy:
    """pi_I's deterministic (mean) correction around the retargeted reference, from a train_tracking checkpoint."""

    stage = "tracking"

    def __init__(self, checkpoint: Path) -> None:
        self.tracking = FrozenTracking(checkpoint)
        self._scale = None

    def act(self, env, obs) -> torch.Tensor:
        if self._scale is None:
            self._scale = correction_scale(env, self.tracking.bounds)
        return corrected_action(env, self.tracking.correction(obs).to(env.device), self._scale)


class ResidualPolicy:
    """pi_I's correction plus pi_R's deterministic residual (train_tracking + train_residual checkpoints)."""

    stage = "residual"

    def __init__(self, tracking: Path, residual: Path) -> None:
        from egoaero.policy.config import CorrectionBounds
        from egoaero.policy.ppo import load_actor

        self.tracking = FrozenTracking(tracking)
        self.model, meta = load_actor(residual, "residual")
        self.bounds = CorrectionBounds(**meta["bounds"])
        self._scales = None

    @torch.no_grad()
    def act(self, env, obs) -> torch.Tensor:
        if self._scales is None:
            self._scales = correction_scale(env, self.tracking.bounds), correction_scale(env, self.bounds)
        obs = torch.as_tensor(obs, dtype=torch.float32).reshape(env.num_envs, -1).cpu()
        u = self.tracking.correction(obs)
        v = self.model.mean_action(torch.cat([obs, u], dim=-1))
        return residual_action(env, u.to(env.device), v.to(env.device), *self._scales)


def make_policy(kind: str, run_root: Path) -> Policy:
    """The policy of `kind`; learned ones load their stages' checkpoints from the run directory."""
    from egoaero.io import SequenceError
    from egoaero.pipeline import outputs

    if kind not in POLICY_KINDS:
        raise ValueError(f"policy.kind must be one of {', '.join(POLICY_KINDS)}, got '{kind}'")
    if kind == "replay":
        return ReplayPolicy()
    need = [(outputs.TRACKING_POLICY, "train_tracking")]
    if kind == "residual":
        need.append((outputs.RESIDUAL_POLICY, "train_residual"))
    paths = []
    for rel, stage in need:
        path = Path(run_root) / rel
        if not path.is_file():
            raise SequenceError(path, f"missing: policy.kind={kind} needs the {stage} stage's policy (run it first)")
        paths.append(path)
    return TrackingPolicy(paths[0]) if kind == "tracking" else ResidualPolicy(*paths)
