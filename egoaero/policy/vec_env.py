"""Many EgoAeroTrack envs behind one torch interface: physx_cpu allows one env per process, so the CPU path runs
them in gymnasium's AsyncVectorEnv (one process each); physx_cuda batches them in one ManiSkill scene. The
learner sees the same thing either way: (N,...) torch tensors, episodes reset in the step that ends them."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from egoaero.policy.actions import ActionSpec, policy_env
from egoaero.robot.config import EnvConfig


@dataclass(frozen=True)
class VecStep:
    """One vector step. obs (N,O) after the step (a new episode's first observation where one ended);
    final_obs (N,O) the observation the action led to (before that reset); reward, terminated, truncated (N,);
    stats: (N,) floats of the step before any reset (success, fail, reward_<term>)."""

    obs: torch.Tensor
    final_obs: torch.Tensor
    reward: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    stats: dict[str, torch.Tensor]

    def finite(self) -> tuple[VecStep, int]:
        """This step with non-finite observations, rewards and stats set to 0, and how many envs had any. A PhysX
        blow-up (deep interpenetration) fails its env, which resets; but its last observation and reward would
        put a NaN into a value target or the return normaliser, and from there into every parameter."""
        bad = ~(torch.isfinite(self.obs).all(-1) & torch.isfinite(self.final_obs).all(-1)
                & torch.isfinite(self.reward))
        if not bool(bad.any()):
            return self, 0

        def clean(x: torch.Tensor) -> torch.Tensor:
            return torch.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)

        return replace(self, obs=clean(self.obs), final_obs=clean(self.final_obs), reward=clean(self.reward),
                       stats={k: clean(v) for k, v in self.stats.items()}), int(bad.sum())


class TrainingInfo(gym.Wrapper):
    """Only what the learner logs leaves the env (the per-step info also holds keypoints and poses, which would
    cross the process boundary every step for nothing): success, fail and the reward terms, (N,) floats."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        lean = {"success": info["success"].float(), "fail": info["fail"].float()}
        lean.update({f"reward_{k}": v.float() for k, v in info["reward_terms"].items()})
        return obs, reward, terminated, truncated, lean

    def reset(self, **kwargs):
        obs, _ = self.env.reset(**kwargs)
        return obs, {}


def training_env(task_dir: Path, env_cfg: EnvConfig, spec: ActionSpec, random_start: bool,
                 **kwargs) -> tuple[gym.Env, gym.Wrapper]:
    """(the env to step, its policy view) for a learning stage: the stage's observations and actions, dense
    reward, lean infos."""
    from egoaero.robot.env import make_env

    env = make_env(task_dir, env_cfg, stage=spec.stage, random_start=random_start, reward_mode="dense", **kwargs)
    view = policy_env(env, spec)
    return TrainingInfo(view), view


def _worker(task_dir: Path, env_cfg: EnvConfig, spec: ActionSpec, random_start: bool):
    def make() -> gym.Env:
        from mani_skill.utils.wrappers.gymnasium import CPUGymWrapper

        torch.set_num_threads(1)  # one core per env process
        env, view = training_env(task_dir, env_cfg, spec, random_start)
        env = CPUGymWrapper(env)
        # the policy's spaces (CPUGymWrapper copies the unwrapped env's joint-target and observation boxes)
        env.action_space = view.single_action_space
        env.observation_space = view.single_observation_space
        return env

    return make


class CpuVecEnv:
    """N physx_cpu envs, one process each (gymnasium AsyncVectorEnv, same-step autoreset)."""

    def __init__(self, task_dir: Path, env_cfg: EnvConfig, spec: ActionSpec, random_start: bool, num_envs: int,
                 device: torch.device) -> None:
        from gymnasium.vector import AsyncVectorEnv, AutoresetMode

        fns = [_worker(task_dir, env_cfg, spec, random_start) for _ in range(num_envs)]
        self.venv = AsyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP, context="forkserver")
        self.num_envs = num_envs
        self.device = device
        self.obs_dim = int(np.prod(self.venv.single_observation_space.shape))
        self.act_dim = int(np.prod(self.venv.single_action_space.shape))

    def _t(self, x) -> torch.Tensor:
        return torch.as_tensor(np.asarray(x), dtype=torch.float32, device=self.device)

    def reset(self, seed: int) -> torch.Tensor:
        """Seeded resets: env i gets seed + i."""
        obs, _ = self.venv.reset(seed=seed)
        return self._t(obs)

    def step(self, action: torch.Tensor) -> VecStep:
        obs, reward, terminated, truncated, info = self.venv.step(action.detach().cpu().numpy())
        done = np.logical_or(terminated, truncated)
        final_obs = np.array(obs, np.float32, copy=True)
        final_info = info.get("final_info", {})
        stats = {}
        for i in np.flatnonzero(done):
            final_obs[i] = info["final_obs"][i]
        keys = [k for k in {**info, **final_info} if not k.startswith("_") and k not in ("final_obs", "final_info")]
        for k in keys:
            now = np.asarray(info.get(k, np.zeros(self.num_envs)), np.float32)
            end = np.asarray(final_info.get(k, np.zeros(self.num_envs)), np.float32)
            stats[k] = self._t(np.where(done, end, now))
        return VecStep(self._t(obs), self._t(final_obs), self._t(reward), self._t(terminated).bool(),
                       self._t(truncated).bool(), stats)

    def close(self) -> None:
        self.venv.close()


class GpuVecEnv:
    """N envs batched in one physx_cuda scene (ManiSkillVectorEnv, same-step autoreset)."""

    def __init__(self, task_dir: Path, env_cfg: EnvConfig, spec: ActionSpec, random_start: bool, num_envs: int,
                 device: torch.device) -> None:
        from mani_skill.vector.wrappers.gymnasium import ManiSkillVectorEnv

        env, view = training_env(task_dir, env_cfg, spec, random_start, num_envs=num_envs)
        self.venv = ManiSkillVectorEnv(env, num_envs, auto_reset=True, ignore_terminations=False)
        self.num_envs = num_envs
        self.device = device
        self.obs_dim = int(np.prod(view.single_observation_space.shape))
        self.act_dim = int(np.prod(view.single_action_space.shape))

    def reset(self, seed: int) -> torch.Tensor:
        obs, _ = self.venv.reset(seed=seed)
        return obs.float().to(self.device)

    def step(self, action: torch.Tensor) -> VecStep:
        obs, reward, terminated, truncated, info = self.venv.step(action)
        step_info = info["final_info"] if "final_info" in info else info
        final_obs = info.get("final_observation", obs)
        stats = {k: v.float().to(self.device) for k, v in step_info.items() if isinstance(v, torch.Tensor)}
        return VecStep(obs.float().to(self.device), final_obs.float().to(self.device), reward.float().to(self.device),
                       terminated.bool().to(self.device), truncated.bool().to(self.device), stats)

    def close(self) -> None:
        self.venv.close()


def make_vec_env(task_dir: Path, env_cfg: EnvConfig, spec: ActionSpec, random_start: bool, num_envs: int,
                 device: torch.device) -> CpuVecEnv | GpuVecEnv:
    """The training envs of robot.env.sim_backend (physx_cpu: processes, physx_cuda: one batched scene)."""
    cls = GpuVecEnv if env_cfg.sim_backend in ("physx_cuda", "gpu") else CpuVecEnv
    return cls(Path(task_dir), env_cfg, spec, random_start, num_envs, device)
