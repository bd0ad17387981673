"""Benchmark of stage track_object: the memory-pool tracker against its baselines on synthetic sequences.

Prints JSON: per method and mode (clean / hard) the metrics contract's object block averaged over the sequences
(rot_err_deg_mean, trans_err_mm_mean, add_auc, adds_auc, add_mean_mm), frames/s, where the time goes, peak RSS,
the per-sequence rows and, for --hard sequences, how many frames after the occluder leaves the tracker needs to be
back within 2 deg / 5 mm (recovery_frames) and within 5 mm ADD-S (recovery_frames_adds5mm); it must then stay
there for `--settle` frames.

Each (method, sequence) runs in its own process (`egoaero run ... --until track_object` then `egoaero eval`), so
peak RSS is that of the stage alone. Sequences are generated once into --data and reused.

    python bench/track_object.py --data /tmp/bench_track            # the default set: 8 objects x 3 motions
    python bench/track_object.py --methods memory_pool --sequences mug:pick_place ball:push --frames 60

Judge a change on a seed set it was not developed on as well (e.g. --seed 300). Seeds 100-107 and 200-207 gave
hard ADD-S AUC 96.4 / 95.8, while fresh seeds 300-307 gave 84.5 with the same code (2026-12-17).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from common import BIN, add_set_arguments, mean, run_child, sequence

METHODS = ("memory_pool", "icp", "frame_to_frame")


def _errors(seq: Path, run: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame rotation (deg), translation (mm) and ADD-S (mm) errors after the score's first-frame alignment,
    and the ground-truth visibility."""
    import trimesh

    from egoaero.metrics.object import adds_distances
    from egoaero.geometry import se3
    from egoaero.io import Sequence
    from egoaero.metrics.object import rotation_errors_deg, translation_errors_m
    from egoaero.pipeline import outputs

    gt_seq = Sequence.open(seq)
    gt = gt_seq.gt.object_poses
    pred = np.load(run / outputs.OBJECT_POSES)
    valid = np.load(run / outputs.OBJECT_VALID)
    first = int(np.flatnonzero(valid)[0])
    aligned = pred @ se3.inverse(se3.inverse(gt[first]) @ pred[first])
    safe = np.where(valid[:, None, None], aligned, gt)
    rot = np.where(valid, rotation_errors_deg(safe, gt), np.inf)
    trans = np.where(valid, translation_errors_m(safe, gt) * 1e3, np.inf)
    points = trimesh.load(str(gt_seq.gt.object_mesh), force="mesh").sample(500, seed=0)
    adds = np.where(valid, adds_distances(safe, gt, np.asarray(points)) * 1e3, np.inf)
    return rot, trans, adds, gt_seq.gt.load("object_visibility")


def _recovery(ok: np.ndarray, visibility: np.ndarray, settle: int) -> int | None:
    """Frames after the object reappears from its (first) full occlusion until `ok` (per-frame bool: error
    within the bound) holds for `settle` frames; None without an occlusion; the remaining length if never."""
    hidden = np.flatnonzero(visibility < 0.01)
    if hidden.size == 0:
        return None
    back = int(hidden[np.argmax(np.diff(np.r_[hidden, 10**9]) > 1)]) + 1  # end of the first hidden run
    for k in range(back, len(ok)):
        if ok[k:k + settle].all():
            return k - back
    return len(ok) - back


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_set_arguments(ap, "tracker")
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--modes", nargs="+", default=["clean", "hard"], choices=["clean", "hard"])
    ap.add_argument("--settle", type=int, default=10)
    args = ap.parse_args()
    args.data.mkdir(parents=True, exist_ok=True)
    report: dict = {"frames": args.frames, "sequences": args.sequences, "seed": args.seed, "methods": {}}
    for method in args.methods:
        report["methods"][method] = {}
        for mode in args.modes:
            rows = []
            for i, spec in enumerate(args.sequences):
                name, motion = spec.split(":")
                seq = sequence(args.data, name, motion, mode == "hard", args.seed + i, args.frames)
                run = args.data / "runs" / method / seq.name
                overrides = sum((["-o", o] for o in [f"tracker.method={method}", *args.override]), [])
                wall, rss = run_child([str(BIN / "egoaero"), "run", str(seq), "--out", str(run), "--until",
                                     "track_object", *overrides])
                run_child([str(BIN / "egoaero"), "eval", str(seq), str(run), "--json", str(run / "metrics.json"),
                      *overrides])
                metrics = json.loads((run / "metrics.json").read_text())
                record = json.loads((run / "track_object" / "stage.json").read_text())
                rot, trans, adds, vis = _errors(seq, run)
                row = {"sequence": seq.name, **metrics["object"], "fps": record.get("fps"),
                       "peak_rss_mb": round(rss, 1), "status": record.get("status"),
                       "seconds_by_part": record.get("seconds_by_part")}
                if mode == "hard":
                    row["recovery_frames"] = _recovery((rot <= 2.0) & (trans <= 5.0), vis, args.settle)
                    # symmetric objects (bottle, can, jar, ball) have spins no observation pins down: ADD-S too
                    row["recovery_frames_adds5mm"] = _recovery(adds <= 5.0, vis, args.settle)
                rows.append(row)
                print(json.dumps({"method": method, **row}), file=sys.stderr, flush=True)
            summary = {k: mean(rows, k) for k in ("rot_err_deg_mean", "trans_err_mm_mean", "add_auc", "adds_auc",
                                                   "add_mean_mm", "adds_mean_mm", "fps")}
            summary["peak_rss_mb"] = max(r["peak_rss_mb"] for r in rows)
            parts: dict[str, float] = {}
            for r in rows:
                for k, v in (r["seconds_by_part"] or {}).items():
                    parts[k] = parts.get(k, 0.0) + v
            total_frames = args.frames * len(rows)
            summary["ms_per_frame_by_part"] = {k: round(1e3 * v / total_frames, 2) for k, v in parts.items()}
            if mode == "hard":
                rec = [r["recovery_frames"] for r in rows if r.get("recovery_frames") is not None]
                summary["recovery_frames_max"] = max(rec) if rec else None
                rec = [r["recovery_frames_adds5mm"] for r in rows if r.get("recovery_frames_adds5mm") is not None]
                summary["recovery_frames_adds5mm_max"] = max(rec) if rec else None
                summary["recovery_frames_adds5mm_median"] = float(np.median(rec)) if rec else None
            report["methods"][method][mode] = {"summary": summary, "sequences": rows}
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
