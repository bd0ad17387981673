"""How a policy's action becomes the env's pd_joint_pos targets.

Stage I (tracking): the paper initialises pi_I with the retargeted trajectory and lets the human hand reference
supervise it; here its action u in [-1, 1]^A corrects the next reference frame's retargeted joint targets,

    a^I_t = q^ret_{t+1} + b_I * clip(u, -1, 1)        (per joint: b_I from policy.tracking.bounds)

so u = 0 is the retarget-only replay and learning starts from it, never from scratch.

Stage II (residual): on top of the frozen pi_I (its deterministic correction), a bounded residual,

    a_t = a^I_t + Delta a^R_t,   Delta a^R_t = b_R * clip(v, -1, 1)   (b_R from policy.residual.bounds)

with pi_R(v | s^R, a^I) seeing the stage II observation and pi_I's correction.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from egoaero.policy.config import CorrectionBounds


def correction_scale(env, bounds: CorrectionBounds) -> torch.Tensor:
    """(A,) the bound of each pd_joint_pos action component of an EgoAeroTrack env (metres or radians)."""
    root = env.hand_spec.root_joints
    scale = [bounds.root_position if n in root[:3] else bounds.root_rotation if n in root[3:] else bounds.joints
             for n in env.action_joint_names]
    return torch.as_tensor(scale, dtype=torch.float32, device=env.device)


def corrected_action(env, correction: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """(N,A) pd_joint_pos targets: the next reference frame's retargeted joints plus the bounded correction (N,A)."""
    u = torch.as_tensor(correction, dtype=torch.float32, device=env.device).reshape(env.num_envs, -1)
    return env.reference_action(env.frame + 1) + scale * u.clamp(-1.0, 1.0)


class FrozenTracking:
    """pi_I from a train_tracking checkpoint: its deterministic (mean) correction, for stage I observations or for
    stage II ones (whose first entries are the stage I observation: the env adds the stage II keys after)."""

    def __init__(self, checkpoint: Path) -> None:
        from egoaero.policy.ppo import load_actor

        self.model, meta = load_actor(checkpoint, "tracking")
        self.obs_dim = self.model.obs_norm.mean.numel()
        self.bounds = CorrectionBounds(**meta["bounds"])

    @torch.no_grad()
    def correction(self, obs: torch.Tensor) -> torch.Tensor:
        """(N,A) u^I for observations (N,O >= obs_dim)."""
        obs = torch.as_tensor(obs, dtype=torch.float32).cpu()
        return self.model.mean_action(obs.reshape(len(obs), -1)[:, :self.obs_dim])


@dataclass(frozen=True)
class ActionSpec:
    """What a learning stage's policy outputs: stage "tracking" (corrections, bounds b_I) or "residual" (residuals
    with bounds b_R on top of the frozen pi_I of tracking_checkpoint)."""

    stage: str
    bounds: CorrectionBounds
    tracking_checkpoint: str | None = None


class ReferenceCorrection(gym.ActionWrapper):
    """An EgoAeroTrack env whose actions are corrections in [-1, 1]^A around the retargeted reference."""

    def __init__(self, env: gym.Env, bounds: CorrectionBounds) -> None:
        super().__init__(env)
        self._scale = correction_scale(env.unwrapped, bounds)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (self._scale.numel(),), np.float32)
        self.single_observation_space = env.unwrapped.single_observation_space

    def action(self, action):
        return corrected_action(self.env.unwrapped, action, self._scale)


class ResidualOnTracking(gym.Wrapper):
    """A stage II env whose actions are residuals in [-1, 1]^A on top of the frozen pi_I; its observations are the
    stage II observation followed by pi_I's correction u^I for it."""

    def __init__(self, env: gym.Env, bounds: CorrectionBounds, tracking: FrozenTracking) -> None:
        super().__init__(env)
        base = env.unwrapped
        if base.stage != "residual":
            raise ValueError("ResidualOnTracking needs an env built with stage='residual'")
        self.tracking = tracking
        self._res_scale = correction_scale(base, bounds)
        self._track_scale = correction_scale(base, tracking.bounds)
        a = self._res_scale.numel()
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (a,), np.float32)
        o = int(np.prod(base.single_observation_space.shape)) + a
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (o,), np.float32)
        self._u = None

    def _observe(self, obs: torch.Tensor) -> torch.Tensor:
        self._u = self.tracking.correction(obs).to(obs.device)
        return torch.cat([obs.reshape(len(obs), -1), self._u], dim=-1)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._observe(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(residual_action(self.env.unwrapped, self._u,
                                                                                  action, self._track_scale,
                                                                                  self._res_scale))
        return self._observe(obs), reward, terminated, truncated, info


def residual_action(env, u_tracking: torch.Tensor, residual: torch.Tensor, track_scale: torch.Tensor,
                    res_scale: torch.Tensor) -> torch.Tensor:
    """(N,A) a^I + Delta a^R: pi_I's corrected target plus the bounded residual, which the env's r_res sees."""
    delta = res_scale * torch.as_tensor(residual, dtype=torch.float32, device=env.device).reshape(
        env.num_envs, -1).clamp(-1.0, 1.0)
    env.set_residual(delta)
    return corrected_action(env, u_tracking, track_scale) + delta


def policy_env(env: gym.Env, spec: ActionSpec) -> gym.Wrapper:
    """The env as the learning stage's policy sees it (single_observation_space / single_action_space set)."""
    if spec.stage == "tracking":
        return ReferenceCorrection(env, spec.bounds)
    if spec.tracking_checkpoint is None:
        raise ValueError("a residual policy needs the stage I checkpoint it builds on")
    return ResidualOnTracking(env, spec.bounds, FrozenTracking(Path(spec.tracking_checkpoint)))
