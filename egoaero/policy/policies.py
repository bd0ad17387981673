"""The policies the evaluate stage rolls out (policy.kind):

    replay    the retarget-only baseline: the retargeted joint trajectory played open loop through the PD
              controllers (ManipTrans reports 4.6% SR for it on OakInk-V2); the peer every learned policy must beat
    tracking  stage I, pi_I from train_tracking: its mean correction around the retargeted reference
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import torch

from egoaero.policy.actions import corrected_action, correction_scale
from egoaero.policy.config import POLICY_KINDS, CorrectionBounds


class Policy(Protocol):
    def act(self, env, obs) -> torch.Tensor:
        """(N,A) the pd_joint_pos action for the env's current state (env: the unwrapped EgoAeroTrack env)."""


class ReplayPolicy:
    """Open-loop replay of the retargeted reference: the joint targets of the next reference frame."""

    def act(self, env, obs) -> torch.Tensor:
        return env.reference_action(env.frame + 1)


class TrackingPolicy:
    """pi_I's deterministic (mean) correction around the retargeted reference, from a train_tracking checkpoint."""

    def __init__(self, checkpoint: Path) -> None:
        from egoaero.policy.networks import ActorCritic
        from egoaero.policy.ppo import load_checkpoint

        state = load_checkpoint(checkpoint)
        cfg = state["config"]
        self.model = ActorCritic(state["obs_dim"], state["act_dim"], tuple(cfg["hidden"]), cfg["init_log_std"])
        self.model.load_state_dict(state["model"])
        self.model.eval()
        self.bounds = CorrectionBounds(**state["meta"]["bounds"])
        self._scale = None

    @torch.no_grad()
    def act(self, env, obs) -> torch.Tensor:
        if self._scale is None:
            self._scale = correction_scale(env, self.bounds)
        u = self.model.mean_action(torch.as_tensor(obs, dtype=torch.float32).reshape(env.num_envs, -1).cpu())
        return corrected_action(env, u.to(env.device), self._scale)


def make_policy(kind: str, run_root: Path) -> Policy:
    """The policy of `kind`; learned ones load their stage's checkpoint from the run directory."""
    from egoaero.io import SequenceError
    from egoaero.pipeline import outputs

    if kind not in POLICY_KINDS:
        raise ValueError(f"policy.kind must be one of {', '.join(POLICY_KINDS)}, got '{kind}'")
    if kind == "replay":
        return ReplayPolicy()
    path = Path(run_root) / outputs.TRACKING_POLICY
    if not path.is_file():
        raise SequenceError(path, "missing: policy.kind=tracking needs the train_tracking stage's policy (run it first)")
    return TrackingPolicy(path)
