"""Stage `train_tracking`: stage I of the paper's two-stage residual policy learning, the hand-trajectory tracking
policy pi_I trained with PPO in the task's simulation (egoaero.policy.train).

Input: build_task/ (the task directory). Outputs (egoaero.pipeline.outputs): TRACKING_POLICY, the checkpoint
(actor-critic with its observation normaliser, action bounds recorded); TRACKING_CURVE, one row per PPO iteration
(steps, steps/s, reward terms, success, fail, episode length, losses). A killed run resumes from
<run>/train_tracking.resume.pt. Trains nothing (a record that says why) when policy.kind needs no learned policy or
the task is unusable.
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

LEARNED = ("tracking",)


def _train_tracking(ctx: StageContext) -> dict[str, Any]:
    cfg = build_section(PolicyConfig, ctx.params, "policy")
    if cfg.kind not in LEARNED:
        print(f"train_tracking: policy.kind={cfg.kind} needs no stage I policy; nothing trained")
        return {"trained": False, "skipped": f"policy.kind={cfg.kind}"}
    task_dir, head = task_directory(ctx, "train_tracking")
    if head.get("usable") is False:
        print(f"train_tracking: build_task: {head.get('reason')}; nothing trained")
        return {"trained": False, "skipped": f"build_task: {head.get('reason')}"}
    from egoaero.policy.train import train_tracking  # mani-skill: imported only where a simulation runs

    robot = robot_config(ctx.params)
    resume = ctx.run.root / "train_tracking.resume.pt"
    c = cfg.ppo
    iterations = max(1, -(-c.total_steps // (c.num_envs * c.rollout_steps)))
    t0, resumed_at = time.perf_counter(), None

    def progress(row: dict[str, Any]) -> None:
        nonlocal resumed_at
        if resumed_at is None:
            resumed_at = row["iteration"] - 1
        eta = (time.perf_counter() - t0) / (row["iteration"] - resumed_at) * (iterations - row["iteration"])
        print(f"train_tracking: iteration {row['iteration']}/{iterations}, {row['steps']} steps, "
              f"{row['steps_per_s']:.0f} steps/s, reward {row['reward']:.3f}, success {row['success']:.2f}, "
              f"fail {row['fail']:.2f}, ETA {eta:.0f} s", flush=True)

    ppo = train_tracking(task_dir, robot.env, cfg, resume, progress)
    ppo.save(ctx.output(outputs.TRACKING_POLICY))
    atomic_write_json(ctx.output(outputs.TRACKING_CURVE), {"curve": ppo.curve})
    resume.unlink(missing_ok=True)
    last = ppo.curve[-1]
    collect = sum(r["collect_seconds"] for r in ppo.curve)
    update = sum(r["update_seconds"] for r in ppo.curve)
    return {"trained": True, "iterations": ppo.iteration, "env_steps": last["steps"],
            "train_seconds": last["seconds"], "steps_per_s": round(last["steps"] / max(last["seconds"], 1e-9), 1),
            "learner_fraction": round(update / max(collect + update, 1e-9), 4),
            "final_success": last["success"], "final_reward": last["reward"], "bounds": asdict(cfg.tracking.bounds)}


TRAIN_TRACKING = Stage("train_tracking", _train_tracking, per_frame=False)
