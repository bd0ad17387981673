"""The two learning stages of the paper's residual policy learning, PPO in the task's EgoAeroTrack env:

    tracking  stage I, pi_I: corrections around the retargeted reference, stage I observations, reward r^I
    residual  stage II, pi_R: residuals on the frozen pi_I, stage II observations + a^I, reward r^R
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable

import torch

from egoaero.config import ConfigError
from egoaero.policy.actions import ActionSpec
from egoaero.policy.config import PolicyConfig
from egoaero.policy.ppo import PPO, load_checkpoint
from egoaero.policy.vec_env import make_vec_env
from egoaero.robot.config import EnvConfig

LEARNING_STAGES = ("tracking", "residual")


def train_policy(task_dir: Path, env_cfg: EnvConfig, cfg: PolicyConfig, stage: str, resume: Path,
                 tracking_checkpoint: Path | None = None,
                 progress: Callable[[dict[str, Any]], None] | None = None) -> PPO:
    """Train the `stage` policy for cfg.ppo.total_steps (residual: on the pi_I of `tracking_checkpoint`).

    `resume` is the checkpoint file: a run killed after a checkpoint resumes from it when its config, seed,
    stage and task shape are the same (and starts over otherwise).
    """
    if stage not in LEARNING_STAGES:
        raise ValueError(f"learning stage must be one of {', '.join(LEARNING_STAGES)}, got '{stage}'")
    c = cfg.ppo
    needs_cuda = [k for k, on in (("policy.ppo.device=" + c.device, c.device.startswith("cuda")),
                                  ("robot.env.sim_backend=physx_cuda", env_cfg.sim_backend == "physx_cuda")) if on]
    if needs_cuda and not torch.cuda.is_available():
        raise ConfigError(f"{' and '.join(needs_cuda)} need a CUDA GPU, and torch sees none: train on the CPU "
                           "defaults (without +hardware=gpu)")
    learn = getattr(cfg, stage)
    spec = ActionSpec(stage, learn.bounds, str(tracking_checkpoint) if tracking_checkpoint else None)
    device = torch.device(c.device)
    venv = make_vec_env(task_dir, env_cfg, spec, learn.random_start, c.num_envs, device)
    torch.set_num_threads(c.torch_threads)  # after the envs: building one in this process sets it to 1
    try:
        ppo = PPO(c, venv.obs_dim, venv.act_dim, cfg.seed, device)
        ppo.meta = {"stage": stage, "bounds": asdict(learn.bounds)}
        if tracking_checkpoint is not None:
            ppo.meta["tracking_iterations"] = int(load_checkpoint(tracking_checkpoint)["iteration"])
        if resume.is_file():
            state = load_checkpoint(resume)
            same = (state["config"] == ppo.state_dict()["config"] and state["seed"] == cfg.seed
                    and state["obs_dim"] == venv.obs_dim and state["act_dim"] == venv.act_dim
                    and state.get("meta") == ppo.meta)
            if same:
                ppo.load(state)
                print(f"train_{stage}: resuming at iteration {ppo.iteration}/{ppo.iterations} from {resume}",
                      flush=True)
        ppo.train(venv, checkpoint=resume, progress=progress)
    finally:
        venv.close()
    return ppo
