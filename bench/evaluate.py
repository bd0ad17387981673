"""Benchmark the evaluate stage: the configured policy (default: the replay baseline) on several demos x N seeds;
prints JSON with the policy block per demo, the total wall time and peak RSS.

Each demo's run must hold build_task/ (e.g. `make demo`). The stage runs in its own process per demo, as DVC runs
it, and its outputs go to a scratch copy of the run (the demo runs are left untouched).

    .venv/bin/python bench/evaluate.py [--runs runs/demo_mug runs/demo_bottle runs/demo_box] [-o policy.seeds=10]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import run_child  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", nargs="+", type=Path,
                    default=[ROOT / "runs" / f"demo_{n}" for n in ("mug", "bottle", "box")])
    ap.add_argument("-o", "--override", action="append", default=[], help="config override (policy.key=value)")
    args = ap.parse_args()
    rows, t0, peak = [], time.perf_counter(), 0.0
    with tempfile.TemporaryDirectory() as scratch:
        for run in args.runs:
            work = Path(scratch) / run.name
            shutil.copytree(run / "build_task", work / "build_task")
            # The stage's own code in a child process (evaluate reads only the task directory of the run).
            code = ("import sys; from pathlib import Path; from egoaero.config import compose; "
                    "from egoaero.pipeline import run_stage; "
                    "run_stage('evaluate', Path(sys.argv[1]), Path(sys.argv[2]), compose(sys.argv[3:]))")
            seconds, rss = run_child([sys.executable, "-c", code, str(ROOT / "data" / run.name), str(work),
                                      *args.override])
            peak = max(peak, rss)
            block = json.loads((work / "evaluate" / "policy_metrics.json").read_text())
            record = json.loads((work / "evaluate" / "stage.json").read_text())
            rows.append({"run": run.name, "seconds": round(seconds, 2), "peak_rss_mb": round(rss, 1), **block,
                         "control_steps_per_s": record["control_steps_per_s"]})
    out = {"bench": "evaluate", "demos": len(rows), "seconds_total": round(time.perf_counter() - t0, 2),
           "peak_rss_mb": round(peak, 1), "overrides": args.override, "rows": rows}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
