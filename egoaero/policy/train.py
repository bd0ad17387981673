"""Stage I training: PPO on bounded corrections around the retargeted reference (egoaero.policy.actions), in the
task's EgoAeroTrack env with the stage I observations and reward r^I."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable

import torch

from egoaero.policy.config import PolicyConfig
from egoaero.policy.ppo import PPO, load_checkpoint
from egoaero.policy.vec_env import make_vec_env
from egoaero.robot.config import EnvConfig


def train_tracking(task_dir: Path, env_cfg: EnvConfig, cfg: PolicyConfig, resume: Path,
                   progress: Callable[[dict[str, Any]], None] | None = None) -> PPO:
    """Train pi_I for cfg.ppo.total_steps; `resume` is the checkpoint file: a run killed after a checkpoint resumes
    from it when its config, seed and task shape are the same (and starts over otherwise)."""
    c = cfg.ppo
    device = torch.device(c.device)
    venv = make_vec_env(task_dir, env_cfg, "tracking", cfg.tracking.bounds, cfg.tracking.random_start, c.num_envs,
                        device)
    torch.set_num_threads(c.torch_threads)  # after the envs: building one in this process sets it to 1
    try:
        ppo = PPO(c, venv.obs_dim, venv.act_dim, cfg.seed, device)
        ppo.meta = {"stage": "tracking", "bounds": asdict(cfg.tracking.bounds)}
        if resume.is_file():
            state = load_checkpoint(resume)
            same = (state["config"] == ppo.state_dict()["config"] and state["seed"] == cfg.seed
                    and state["obs_dim"] == venv.obs_dim and state["act_dim"] == venv.act_dim
                    and state.get("meta") == ppo.meta)
            if same:
                ppo.load(state)
                print(f"train_tracking: resuming at iteration {ppo.iteration}/{ppo.iterations} from {resume}",
                      flush=True)
        ppo.train(venv, checkpoint=resume, progress=progress)
    finally:
        venv.close()
    return ppo
