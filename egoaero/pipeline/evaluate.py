"""Stage `evaluate`: roll a policy out in the task's simulation over N seeds (egoaero.robot.evaluate).

Input: build_task/ (the task directory). Outputs (egoaero.pipeline.outputs): POLICY_METRICS, the metrics
contract's policy block (E_r, E_t, E_j, E_ft over successful rollouts, SR over all, with the policy kind and the
thresholds); POLICY_ROLLOUTS, one record per rollout (egoaero.robot.evaluate.Rollout.record);
POLICY_TRAJECTORIES, the simulated object poses and robot keypoints of every rollout; with policy.video,
POLICY_VIDEO, the first rollout rendered as MP4. The success thresholds are
the metrics contract's (score.policy). An unusable task (build_task says why) gets a policy block with no rollout
and the reason, and no trajectories.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import Any

import numpy as np

from egoaero.config import build_section
from egoaero.io import atomic_save_npz, atomic_write_json
from egoaero.metrics.policy import SuccessThresholds, policy_metrics
from egoaero.pipeline import outputs
from egoaero.pipeline.build_task import task_directory
from egoaero.pipeline.retarget import robot_config
from egoaero.pipeline.stage import Stage, StageContext
from egoaero.policy.config import PolicyConfig
from egoaero.policy.policies import make_policy
from egoaero.robot.evaluate import run_rollout
from egoaero.robot.video import rendering_env, write_mp4


def _evaluate(ctx: StageContext) -> dict[str, Any]:
    cfg = build_section(PolicyConfig, ctx.params, "policy")
    robot = robot_config(ctx.params)
    tau = ctx.params["score"]["policy"]
    thresholds = SuccessThresholds(rot_deg=float(tau["rot_deg"]), trans_cm=float(tau["trans_cm"]),
                                   joint_cm=float(tau["joint_cm"]), fingertip_cm=float(tau["fingertip_cm"]))
    task_dir, head = task_directory(ctx)
    if head.get("usable") is False:
        # Nothing to simulate: the policy block says so (no errors, no SR) and why.
        why = f"build_task: {head.get('reason')}"
        print(f"evaluate: {why}; no rollout")
        atomic_write_json(ctx.output(outputs.POLICY_METRICS), {"kind": cfg.kind, "n_rollouts": 0, "skipped": why})
        atomic_write_json(ctx.output(outputs.POLICY_ROLLOUTS), {"kind": cfg.kind, "rollouts": [], "skipped": why})
        return {"rollouts": 0, "kind": cfg.kind, "skipped": why}
    policy = make_policy(cfg.kind, ctx.run.root)
    from egoaero.robot.env import make_env  # mani-skill: imported only where a simulation runs

    t0 = time.perf_counter()

    def make(**render: Any):
        return make_env(task_dir, robot.env, stage=policy.stage, early_termination=False, reward_mode="none",
                        obs_mode="state", **render)

    # With policy.video the env renders (visual meshes added; the physics is the same) and the first rollout is
    # recorded; a machine without a render device is refused here, before any rollout.
    env = make() if cfg.video == "none" else rendering_env(make, cfg.video)
    try:
        rollouts = []
        for i in range(cfg.seeds):
            video: list[np.ndarray] | None = [] if cfg.video != "none" and i == 0 else None
            rollouts.append(run_rollout(env, policy, cfg.seed + i, video))
            if video:
                write_mp4(video, ctx.output(outputs.POLICY_VIDEO), env.unwrapped.task.fps)
            print(f"evaluate: rollout {i + 1}/{cfg.seeds}", flush=True)
    finally:
        env.close()
    block = policy_metrics([r.errors for r in rollouts], thresholds=thresholds)
    block.update(kind=cfg.kind, thresholds=asdict(thresholds))
    atomic_write_json(ctx.output(outputs.POLICY_METRICS), block)
    records = [r.record(thresholds) for r in rollouts]
    diverged = sum(r.errors.diverged for r in rollouts)
    if diverged:
        print(f"evaluate: {diverged} of {len(rollouts)} rollouts diverged (non-finite simulated state): failures")
    atomic_write_json(ctx.output(outputs.POLICY_ROLLOUTS), {"kind": cfg.kind, "rollouts": records})
    atomic_save_npz(ctx.output(outputs.POLICY_TRAJECTORIES),
                    seeds=np.array([r.seed for r in rollouts]),
                    object_poses=np.stack([r.object_poses for r in rollouts]),
                    keypoints=np.stack([r.keypoints for r in rollouts]),
                    frames=np.stack([r.frames for r in rollouts]))
    steps = sum(r.steps for r in rollouts)
    sim = sum(r.seconds for r in rollouts)
    return {"rollouts": len(rollouts), "kind": cfg.kind, "SR": block["SR"], "diverged": diverged,
            "control_steps": steps,
            "control_steps_per_s": round(steps / max(sim, 1e-9), 1),
            "wall_seconds": round(time.perf_counter() - t0, 3)}


EVALUATE = Stage("evaluate", _evaluate, per_frame=False)
