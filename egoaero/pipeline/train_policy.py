"""Stages `train_tracking` and `train_residual`: the paper's two-stage residual policy learning, PPO in the task's
simulation (egoaero.policy.train).

    train_tracking  stage I, the hand-trajectory tracking policy pi_I
    train_residual  stage II, the object-contact residual pi_R on the frozen pi_I (train_tracking's policy)

Input: build_task/ (the task directory); train_residual also train_tracking/. Outputs (egoaero.pipeline.outputs):
the checkpoint (actor-critic with its observation normaliser; stage and action bounds recorded) and the learning
curve, one row per PPO iteration (steps, steps/s, reward terms, success, fail, episode length, losses). A killed
run resumes from <run>/<stage>.resume.pt. A stage trains nothing (its record says why) when policy.kind does not
need it or the task is unusable.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import Any

from egoaero.config import build_section
from egoaero.io import atomic_write_json
from egoaero.pipeline import outputs
from egoaero.pipeline.build_task import task_directory
from egoaero.pipeline.retarget import robot_config
from egoaero.pipeline.stage import Stage, StageContext
from egoaero.policy.config import PolicyConfig

# learning stage -> (pipeline stage, the policy kinds that need it, its checkpoint, its curve)
_STAGES = {
    "tracking": ("train_tracking", ("tracking", "residual"), outputs.TRACKING_POLICY, outputs.TRACKING_CURVE),
    "residual": ("train_residual", ("residual",), outputs.RESIDUAL_POLICY, outputs.RESIDUAL_CURVE),
}


def _train(stage: str, ctx: StageContext) -> dict[str, Any]:
    name, kinds, policy_out, curve_out = _STAGES[stage]
    cfg = build_section(PolicyConfig, ctx.params, "policy")
    if cfg.kind not in kinds:
        print(f"{name}: policy.kind={cfg.kind} needs no {stage} policy; nothing trained")
        return {"trained": False, "skipped": f"policy.kind={cfg.kind}"}
    task_dir, head = task_directory(ctx)
    if head.get("usable") is False:
        print(f"{name}: build_task: {head.get('reason')}; nothing trained")
        return {"trained": False, "skipped": f"build_task: {head.get('reason')}"}
    tracking = None
    if stage == "residual":
        tracking = ctx.need(outputs.TRACKING_POLICY)
    from egoaero.policy.train import train_policy  # mani-skill: imported only where a simulation runs

    c = cfg.ppo
    iterations = max(1, -(-c.total_steps // (c.num_envs * c.rollout_steps)))
    t0, resumed_at = time.perf_counter(), None

    def progress(row: dict[str, Any]) -> None:
        nonlocal resumed_at
        if resumed_at is None:
            resumed_at = row["iteration"] - 1
        eta = (time.perf_counter() - t0) / (row["iteration"] - resumed_at) * (iterations - row["iteration"])
        print(f"{name}: iteration {row['iteration']}/{iterations}, {row['steps']} steps, "
              f"{row['steps_per_s']:.0f} steps/s, reward {row['reward']:.3f}, success {row['success']:.2f}, "
              f"fail {row['fail']:.2f}, ETA {eta:.0f} s", flush=True)

    resume = ctx.run.root / f"{name}.resume.pt"
    ppo = train_policy(task_dir, robot_config(ctx.params).env, cfg, stage, resume, tracking, progress)
    ppo.save(ctx.output(policy_out))
    atomic_write_json(ctx.output(curve_out), {"curve": ppo.curve})
    resume.unlink(missing_ok=True)
    last = ppo.curve[-1]
    collect = sum(r["collect_seconds"] for r in ppo.curve)
    update = sum(r["update_seconds"] for r in ppo.curve)
    return {"trained": True, "iterations": ppo.iteration, "env_steps": last["steps"],
            "train_seconds": last["seconds"], "steps_per_s": round(last["steps"] / max(last["seconds"], 1e-9), 1),
            "learner_fraction": round(update / max(collect + update, 1e-9), 4),
            "final_success": last["success"], "final_reward": last["reward"],
            "bounds": asdict(getattr(cfg, stage).bounds),
            # env steps whose simulation blew up (observation or reward not finite: zeroed, the env reset)
            "nonfinite_steps": sum(int(r.get("nonfinite", 0)) for r in ppo.curve)}


def _train_tracking(ctx: StageContext) -> dict[str, Any]:
    return _train("tracking", ctx)


def _train_residual(ctx: StageContext) -> dict[str, Any]:
    return _train("residual", ctx)


TRAIN_TRACKING = Stage("train_tracking", _train_tracking, per_frame=False)
TRAIN_RESIDUAL = Stage("train_residual", _train_residual, per_frame=False)
