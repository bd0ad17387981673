"""Benchmark of stage ego_motion: camera trajectory accuracy and speed on synthetic head-mounted sequences.

Prints JSON: per method (`slam.method`) the camera block of the metrics contract (ate_rmse_mm, rpe_trans_rmse_mm,
as evo computes them) averaged over the sequences, frames/s of the stage, peak RSS, the share of frames each
pose source placed (visual / icp / lost) and the per-sequence rows, for clean and `--hard` sequences (a forearm
sweeping through the view, imperfect masks). Each (method, sequence) runs in its own process.

    python bench/ego_motion.py --data /tmp/bench_track
    python bench/ego_motion.py --methods kiss_icp --modes clean -o slam.kiss.voxel_size=0.05
    python bench/ego_motion.py --no-masks      # the depth-only recording case: no hand or object masks
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from common import add_set_arguments, linked_view, mean, run_child, sequence

REPO = Path(__file__).resolve().parents[1]
METHODS = ("visual_kiss", "kiss_icp")


def _child(seq: Path, run: Path, overrides: list[str]) -> None:
    sys.path.insert(0, str(REPO))
    from egoaero.config import compose
    from egoaero.io import RunLayout
    from egoaero.pipeline.ego_motion import EGO_MOTION
    from egoaero.pipeline.stage import StageContext

    EGO_MOTION(StageContext(sequence=seq, run=RunLayout(run), params=compose(overrides)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_set_arguments(ap, "slam")
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--modes", nargs="+", default=["clean", "hard"], choices=["clean", "hard"])
    ap.add_argument("--no-masks", action="store_true", help="run without the sequences' masks")
    ap.add_argument("--child", nargs=2, type=Path, metavar=("SEQ", "RUN"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(*args.child, args.override)
        return
    sys.path.insert(0, str(REPO))
    from egoaero.io import Sequence
    from egoaero.pipeline.score import camera_block
    from egoaero.slam.ego_motion import PoseSource

    args.data.mkdir(parents=True, exist_ok=True)
    report: dict = {"frames": args.frames, "sequences": args.sequences, "seed": args.seed, "masks": not args.no_masks,
                    "overrides": args.override, "methods": {}}
    for method in args.methods:
        report["methods"][method] = {}
        for mode in args.modes:
            rows = []
            for i, spec in enumerate(args.sequences):
                name, motion = spec.split(":")
                seq = sequence(args.data, name, motion, mode == "hard", args.seed + i, args.frames)
                if args.no_masks:
                    seq = linked_view(seq, args.data / "no_masks" / seq.name, ("masks",))
                run = args.data / "runs" / "ego_motion" / ("no_masks" if args.no_masks else "masks") / method / seq.name
                overrides = sum((["-o", o] for o in [f"slam.method={method}", *args.override]), [])
                wall, rss = run_child([sys.executable, str(Path(__file__).resolve()), "--child", str(seq), str(run),
                                       *overrides])
                metrics = camera_block(run, Sequence.open(seq), {})
                record = json.loads((run / "ego_motion" / "stage.json").read_text())
                source = np.load(run / "ego_motion" / "report.npz")["source"]
                row = {"sequence": seq.name, **{k: round(v, 3) for k, v in metrics.items()}, "fps": record["fps"],
                       "peak_rss_mb": round(rss, 1),
                       **{f"{s.name.lower()}_share": round(float(np.mean(source == s.value)), 3)
                          for s in (PoseSource.VISUAL, PoseSource.ICP, PoseSource.LOST)}}
                rows.append(row)
                print(json.dumps({"method": method, "mode": mode, **row}), file=sys.stderr, flush=True)
            keys = ("ate_rmse_mm", "rpe_trans_rmse_mm", "fps", "visual_share", "icp_share", "lost_share")
            summary = {k: mean(rows, k) for k in keys}
            summary["ate_rmse_mm_max"] = max(r["ate_rmse_mm"] for r in rows)
            summary["peak_rss_mb"] = max(r["peak_rss_mb"] for r in rows)
            report["methods"][method][mode] = {"summary": summary, "sequences": rows}
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
