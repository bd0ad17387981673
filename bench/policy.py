"""Benchmark the two-stage policy learning: per demo, train_tracking then train_residual (policy.kind=residual,
the configured PPO budget), then evaluate the replay baseline, stage I alone and stage I + II over the configured
seeds; prints JSON with each policy block (SR, and E_r/E_t/E_j/E_ft over successful rollouts as the appendix
defines them, plus their means over all rollouts to show progress while SR is 0), training wall time, env steps/s,
the learner's share of the wall time, the learning curves' success and reward against time, and peak RSS.

Each demo's run must hold build_task/ (e.g. `make demo`); every stage runs in its own process, as DVC runs it, on a
scratch copy of the run (the demo runs are left untouched).

    .venv/bin/python bench/policy.py [--runs runs/demo_box ...] [-o policy.ppo.total_steps=60000]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import add_run_arguments, mean, scratch_task, stage_child  # noqa: E402

ERRORS = ("E_r", "E_t", "E_j", "E_ft")


def _curve(path: Path) -> list[dict]:
    rows = json.loads(path.read_text())["curve"]
    keep = max(1, len(rows) // 12)  # a dozen points per curve
    return [{k: r[k] for k in ("steps", "seconds", "steps_per_s", "reward", "success", "fail")}
            for r in rows[keep - 1::keep]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(ap)
    args = ap.parse_args()
    rows, t0, peak = [], time.perf_counter(), 0.0
    with tempfile.TemporaryDirectory() as scratch:
        for run in args.runs:
            work = scratch_task(run, Path(scratch))
            row: dict = {"run": run.name}
            for name in ("train_tracking", "train_residual"):
                seconds, rss = stage_child(name, work, [*args.override, "policy.kind=residual"])
                peak = max(peak, rss)
                record = json.loads((work / name / "stage.json").read_text())
                row[name] = {"seconds": round(seconds, 1), "peak_rss_mb": round(rss, 1),
                             **{k: record[k] for k in ("env_steps", "steps_per_s", "learner_fraction",
                                                       "final_success", "final_reward")},
                             "curve": _curve(work / name / "curve.json")}
            for kind in ("replay", "tracking", "residual"):
                seconds, rss = stage_child("evaluate", work, [*args.override, f"policy.kind={kind}"])
                peak = max(peak, rss)
                block = json.loads((work / "evaluate" / "policy_metrics.json").read_text())
                rollouts = json.loads((work / "evaluate" / "rollouts.json").read_text())["rollouts"]
                # over the rollouts whose simulation did not diverge (their errors are null), and how many did
                means = {f"{k}_all": mean(rollouts, k) for k in ERRORS}
                means["diverged"] = sum(bool(r.get("diverged")) for r in rollouts)
                row[kind] = {**{k: block[k] for k in ("SR", *ERRORS, "n_rollouts")}, **means,
                             "seconds": round(seconds, 1)}
            rows.append(row)
            print(json.dumps({k: (v if not isinstance(v, dict) else {a: b for a, b in v.items() if a != "curve"})
                              for k, v in row.items()}), file=sys.stderr, flush=True)
    sr = {kind: round(sum(r[kind]["SR"] for r in rows) / len(rows), 1) for kind in ("replay", "tracking", "residual")}
    out = {"bench": "policy", "demos": len(rows), "mean_SR": sr, "seconds_total": round(time.perf_counter() - t0, 1),
           "peak_rss_mb": round(peak, 1), "overrides": args.override, "rows": rows}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
