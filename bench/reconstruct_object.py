"""Benchmark of stage reconstruct_object: the neural object field against the TSDF-fusion baseline, each from the
tracker's keyframes with the ground-truth poses AND with the tracked (optimized) poses.

Prints JSON: per method, poses (gt / tracked) and mode (clean / hard) the contract's mesh block averaged over the
sequences (chamfer_mm, accuracy_mm, completion_mm, fscore_5mm), seconds per sequence for the coarse mesh, peak
RSS, the per-sequence rows, and the ratios the targets are stated in (neural / tsdf Chamfer with the same poses,
hard / clean). Each row also says how much of the true surface the keyframes ever saw (observed_share: truth
samples within 5 mm of a keyframe's object depth pixel), the ceiling of what fusion alone can complete.

Tracking runs once per sequence (`egoaero run ... --until track_object`); every (method, poses) reconstruction
runs in its own process so peak RSS is that of the reconstruction alone. Sequences are those of
bench/track_object.py, generated once into --data and reused.

    python bench/reconstruct_object.py --data /tmp/bench_track
    python bench/reconstruct_object.py --sequences mug:pick_place --modes clean --methods neural
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

from common import BIN, DEFAULT_SET, mean, run_child, sequence

METHODS = ("neural", "tsdf")
POSES = ("gt", "tracked")
METRICS = ("chamfer_mm", "accuracy_mm", "completion_mm", "fscore_5mm")


def _observed_share(views: list, truth, threshold: float = 0.005) -> float:
    """Share of the true surface (object frame) within `threshold` of an object depth pixel of the views, whose
    poses are the ground truth's."""
    from scipy.spatial import cKDTree

    from egoaero.recon.reconstruct import observed_points

    cloud = observed_points(views)
    samples = np.asarray(truth.sample(10000, seed=0))
    return float(np.mean(cKDTree(cloud).query(samples)[0] < threshold))


def worker(seq_dir: Path, run_dir: Path, method: str, poses: str, out: Path, overrides: list[str]) -> None:
    """One reconstruction, in this process: the tracker's keyframes with `poses`, the mesh in the ground truth's
    object frame, scored as the score stage does."""
    import trimesh

    from egoaero.config import compose
    from egoaero.io import Sequence
    from egoaero.io.run_layout import RunLayout
    from egoaero.metrics import mesh_metrics
    from egoaero.pipeline import outputs
    from egoaero.pipeline.reconstruct_object import keyframe_views, recon_config, with_tracked_frames
    from egoaero.pipeline.score import _canonical_to_object
    from egoaero.pipeline.stage import StageContext
    from egoaero.pipeline.track_object import hand_surface, tracker_config
    from egoaero.recon.reconstruct import coarse_mesh

    params = compose([*overrides, f"recon.method={method}"])
    cfg, tracker, score = recon_config(params), tracker_config(params), params["score"]
    seq = Sequence.open(seq_dir)
    ctx = StageContext(seq_dir, RunLayout(run_dir), params, stage="reconstruct_object")
    hand = hand_surface(ctx, seq, tracker)
    gt = seq.gt.object_poses
    with np.load(run_dir / outputs.OBJECT_KEYFRAMES) as kf:
        frames, tracked = with_tracked_frames(ctx, kf["frames"], kf["poses"], cfg.frame_stride)
    truth = trimesh.load(str(seq.gt.object_mesh), force="mesh")
    row: dict = {"sequence": seq_dir.name, "method": method, "poses": poses, "views": int(len(frames))}
    if len(frames) == 0:
        row["error"] = "the tracker kept no keyframe"
    else:
        # Ground-truth poses put the canonical frame on the object frame; tracked ones need the score's alignment.
        views = keyframe_views(seq, frames, gt[frames] if poses == "gt" else tracked, tracker.observation,
                               cfg.view_margin_px, hand)
        t0 = time.perf_counter()
        mesh, _ = coarse_mesh(views, cfg)
        row["seconds"] = round(time.perf_counter() - t0, 2)
        if poses == "tracked":
            valid = np.load(run_dir / outputs.OBJECT_VALID)
            mesh.apply_transform(_canonical_to_object(np.load(run_dir / outputs.OBJECT_POSES), gt, valid))
        else:
            row["observed_share"] = round(_observed_share(views, truth), 3)
        row.update({k: round(v, 3) for k, v in mesh_metrics(
            mesh, truth, n_samples=score["mesh_samples"], seed=score["mesh_seed"],
            fscore_threshold=score["fscore_threshold"]).items()})
        row["watertight"] = bool(mesh.is_watertight)
    row["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    out.write_text(json.dumps(row))


def _summary(rows: list[dict]) -> dict:
    ok = [r for r in rows if "error" not in r]
    out = {k: mean(ok, k) for k in (*METRICS, "seconds", "observed_share")}
    out["peak_rss_mb"] = max((r["peak_rss_mb"] for r in rows), default=None)
    out["failed"] = len(rows) - len(ok)
    return out


def _ratio(a: dict, b: dict, key: str = "chamfer_mm") -> float | None:
    return round(a[key] / b[key], 3) if a.get(key) and b.get(key) else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path("/tmp/egoaero_bench_track"))
    ap.add_argument("--sequences", nargs="+", default=list(DEFAULT_SET), help="object:motion pairs")
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--poses", nargs="+", default=list(POSES), choices=POSES)
    ap.add_argument("--modes", nargs="+", default=["clean", "hard"], choices=["clean", "hard"])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--seed", type=int, default=100, help="base seed; sequence i uses seed + i")
    ap.add_argument("-o", "--override", action="append", default=[], help="config override for every run")
    ap.add_argument("--reuse-tracking", action="store_true",
                    help="keep a sequence's earlier track_object run (when sweeping recon.* only)")
    ap.add_argument("--worker", nargs=5, metavar=("SEQ", "RUN", "METHOD", "POSES", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        seq_dir, run_dir, method, poses, out = args.worker
        worker(Path(seq_dir), Path(run_dir), method, poses, Path(out), args.override)
        return
    args.data.mkdir(parents=True, exist_ok=True)
    overrides = sum((["-o", o] for o in args.override), [])
    rows: dict[tuple[str, str, str], list[dict]] = {}
    for mode in args.modes:
        for i, spec in enumerate(args.sequences):
            name, motion = spec.split(":")
            seq = sequence(args.data, name, motion, mode == "hard", args.seed + i, args.frames)
            run = args.data / "runs" / "reconstruct" / seq.name
            if not (args.reuse_tracking and (run / "track_object" / "stage.json").is_file()):
                run_child([str(BIN / "egoaero"), "run", str(seq), "--out", str(run), "--until", "track_object",
                           *overrides])
            for method in args.methods:
                for poses in args.poses:
                    out = run / f"recon_{method}_{poses}.json"
                    wall, rss = run_child([sys.executable, __file__, "--worker", str(seq), str(run), method, poses,
                                           str(out), *overrides])
                    row = {**json.loads(out.read_text()), "wall_s": round(wall, 2), "peak_rss_mb": round(rss, 1)}
                    rows.setdefault((method, poses, mode), []).append(row)
                    print(json.dumps({"mode": mode, **row}), file=sys.stderr, flush=True)
    report: dict = {"frames": args.frames, "sequences": args.sequences, "seed": args.seed, "methods": {}}
    for (method, poses, mode), group in rows.items():
        report["methods"].setdefault(method, {}).setdefault(poses, {})[mode] = {"summary": _summary(group),
                                                                                 "sequences": group}
    ratios: dict = {}
    summ = {key: _summary(group) for key, group in rows.items()}
    for poses in args.poses:
        for mode in args.modes:
            if ("neural", poses, mode) in summ and ("tsdf", poses, mode) in summ:
                ratios[f"neural_over_tsdf_chamfer_{poses}_{mode}"] = _ratio(summ["neural", poses, mode],
                                                                           summ["tsdf", poses, mode])
        for method in args.methods:
            if (method, poses, "hard") in summ and (method, poses, "clean") in summ:
                ratios[f"{method}_hard_over_clean_chamfer_{poses}"] = _ratio(summ[method, poses, "hard"],
                                                                           summ[method, poses, "clean"])
    report["ratios"] = ratios
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
