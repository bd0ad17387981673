"""Benchmark the evaluate stage: the configured policy (default: the replay baseline) on several demos x N seeds;
prints JSON with the policy block per demo, the total wall time and peak RSS.

Each demo's run must hold build_task/ (e.g. `make demo`). The stage runs in its own process per demo, as DVC runs
it, and its outputs go to a scratch copy of the run (the demo runs are left untouched).

    .venv/bin/python bench/evaluate.py [--runs runs/demo_mug runs/demo_bottle runs/demo_box] [-o policy.seeds=10]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import add_run_arguments, scratch_task, stage_child  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(ap)
    args = ap.parse_args()
    rows, t0, peak = [], time.perf_counter(), 0.0
    with tempfile.TemporaryDirectory() as scratch:
        for run in args.runs:
            work = scratch_task(run, Path(scratch))
            seconds, rss = stage_child("evaluate", work, args.override)  # evaluate reads only the task directory
            peak = max(peak, rss)
            block = json.loads((work / "evaluate" / "policy_metrics.json").read_text())
            record = json.loads((work / "evaluate" / "stage.json").read_text())
            rows.append({"run": run.name, "seconds": round(seconds, 2), "peak_rss_mb": round(rss, 1), **block,
                         "control_steps_per_s": record["control_steps_per_s"], "diverged": record.get("diverged")})
    out = {"bench": "evaluate", "demos": len(rows), "seconds_total": round(time.perf_counter() - t0, 2),
           "peak_rss_mb": round(peak, 1), "overrides": args.override, "rows": rows}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
