"""Benchmark EgoAeroTrack-v1 (egoaero/robot/env.py): control steps per second in one process on CPU; prints JSON.

For each task directory (default: the demo runs' build_task/), the replay action is stepped for --steps control
steps (resetting when an episode ends, as training does) in three settings: no observation and no reward (the
simulation and the per-step evaluation alone), stage I observations + dense reward, stage II observations + dense
reward; and a "raw_maniskill" reference: the same scene (table, object parts, hand, physics settings) stepped by
ManiSkill's own code alone (its pd_joint_pos controller, no evaluation, no observation, no reward), which is what
"raw ManiSkill with the same hand" means in issue 7. This machine's speed drifts by tens of percent over hours, so
the reference runs in the same process and hour as the task's settings. Reports steps/s, the milliseconds per step
spent in PhysX and in everything else (ours and ManiSkill's Python, resets included), the object's convex part
count, and peak RSS.

    .venv/bin/python bench/env.py [--tasks runs/demo_mug/build_task ...] [--steps 2000] [-o robot.env.key=value]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from egoaero.config import build_section, compose  # noqa: E402
from egoaero.robot.config import RobotConfig  # noqa: E402
from egoaero.robot.env import make_env  # noqa: E402

RAW = "raw_maniskill"
SETTINGS = ((RAW, "tracking", "none", "none"), ("bare", "tracking", "none", "none"),
            ("stage_I", "tracking", "state", "dense"), ("stage_II", "residual", "state", "dense"))


def _raw_env(task: Path, cfg, stage: str, **kwargs):
    """EgoAeroTrack-v1's scene with ManiSkill's step: BaseEnv's action path, and an evaluation that only ends the
    episode at the clip's end (where the task's success would), so both reset alike."""
    import torch
    from mani_skill.envs.sapien_env import BaseEnv

    from egoaero.robot.env import EgoAeroTrackEnv

    class RawManiSkill(EgoAeroTrackEnv):
        def _step_action(self, action):
            return BaseEnv._step_action(self, action)

        def evaluate(self):
            return {"success": torch.as_tensor(self._episode_index() >= self.ref.T - 1)}

    return RawManiSkill(task_dir=str(task), stage=stage, config=cfg, render_backend="none",
                        control_mode="pd_joint_pos", **kwargs)


def steps_per_second(env, steps: int) -> dict:
    """Steps/s of `env` replaying its reference for `steps` control steps, and the PhysX / other split."""
    u = env.unwrapped
    env.reset(seed=0)
    for _ in range(20):  # warm-up
        env.step(u.reference_action(u.frame + 1))
    env.reset(seed=1)
    # PhysX's share, timed around the scene's substeps: this machine's speed drifts by tens of percent over hours,
    # and the split says whether a change of steps/s is the simulation's or ours.
    physx, scene_step = [0.0], u.scene.step

    def timed_step() -> None:
        t = time.perf_counter()
        scene_step()
        physx[0] += time.perf_counter() - t

    u.scene.step = timed_step
    resets, t0 = 0, time.perf_counter()
    for n in range(steps):
        _, _, term, trunc, _ = env.step(u.reference_action(u.frame + 1))
        if bool(term.any() or trunc.any()):
            env.reset(seed=n)
            resets += 1
    dt = time.perf_counter() - t0
    env.close()
    return {"steps_per_s": round(steps / dt, 1), "resets": resets,
            "physx_ms_per_step": round(physx[0] / steps * 1e3, 3),
            "other_ms_per_step": round((dt - physx[0]) / steps * 1e3, 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", type=Path,
                    default=[ROOT / "runs" / f"demo_{n}" / "build_task" for n in ("mug", "bottle", "box")])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("-o", "--override", action="append", default=[], help="robot.env.key=value")
    args = ap.parse_args()
    cfg = build_section(RobotConfig, compose(args.override), "robot").env
    rows = []
    for task in args.tasks:
        header = json.loads((task / "task.json").read_text())
        row = {"task": str(task), "convex_parts": len(header["object"]["collision"]), "fps": header["fps"]}
        for name, stage, obs, rew in SETTINGS:
            make = _raw_env if name == RAW else make_env
            row[name] = steps_per_second(make(task, cfg, stage=stage, obs_mode=obs, reward_mode=rew), args.steps)
        rows.append(row)
    out = {"bench": "env", "sim_backend": cfg.sim_backend, "substeps": cfg.substeps, "steps": args.steps,
           "mean_steps_per_s": {name: round(sum(r[name]["steps_per_s"] for r in rows) / len(rows), 1)
                                for name, *_ in SETTINGS},
           "rows": rows, "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
