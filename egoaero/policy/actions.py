"""Stage I actions: bounded corrections around the retargeted reference.

The paper initialises pi_I with the retargeted trajectory and lets the human hand reference supervise it; here the
policy's action u in [-1, 1]^A is a correction of the next reference frame's retargeted joint targets,

    a_t = q^ret_{t+1} + b * clip(u, -1, 1)        (per joint: b from policy.tracking.bounds)

so u = 0 is the retarget-only replay and learning starts from it, never from scratch.
"""

from __future__ import annotations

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


class ReferenceCorrection(gym.ActionWrapper):
    """An EgoAeroTrack env whose actions are corrections in [-1, 1]^A around the retargeted reference."""

    def __init__(self, env: gym.Env, bounds: CorrectionBounds) -> None:
        super().__init__(env)
        self._scale = correction_scale(env.unwrapped, bounds)
        a = self._scale.numel()
        single = gym.spaces.Box(-1.0, 1.0, (a,), np.float32)
        self.single_action_space = single
        n = env.unwrapped.num_envs
        self.action_space = single if n == 1 else gym.spaces.Box(-1.0, 1.0, (n, a), np.float32)

    def action(self, action):
        return corrected_action(self.env.unwrapped, action, self._scale)
