"""Benchmark of stage hand: the RGB-D global translation correction on synthetic sequences.

The synthetic estimator (egoaero.synth.estimator) gives the true articulation with angular noise, a per-sequence
depth bias of 2-5 cm along the viewing ray, per-frame jitter and a few missed frames. Prints JSON: per variant
the hand block of the metrics contract averaged over the sequences (root_err_mm_before, root_err_mm_after,
mpjpe_mm), reduction = 1 - after / before (of the mean root errors), frames/s, peak RSS and the per-sequence rows.

Variants: `given` (the estimator's mesh), `joints_only` (hand/estimates.npz without vertices: the open hand is
fitted to the joints first), `no_masks` (no masks/hand or masks/object: depth gating alone).
Each (variant, sequence) runs the stage in its own process, so peak RSS is the stage's alone. Sequences are
generated once into --data and reused (the default set matches bench/track_object.py's, so --data can share it).

    python bench/hand.py --data /tmp/bench_track
    python bench/hand.py --sequences mug:pick_place can:pour --frames 60 --variants given -o hand.max_gap=4
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from common import add_set_arguments, linked_view, mean, run_child, sequence

VARIANTS = ("given", "joints_only", "no_masks")
REPO = Path(__file__).resolve().parents[1]


def _params(overrides: list[str]) -> dict:
    """The composed configuration with the overrides applied."""
    sys.path.insert(0, str(REPO))
    from egoaero.config import compose

    return compose(overrides)


def _child(seq: Path, run: Path, overrides: list[str]) -> None:
    from egoaero.io import RunLayout
    from egoaero.pipeline.hand import HAND
    from egoaero.pipeline.stage import StageContext

    HAND(StageContext(sequence=seq, run=RunLayout(run), params=_params(overrides)))


def _variant(seq: Path, variant: str, data: Path) -> Path:
    """A view of `seq` for the variant: links to its files, minus the vertices or the masks."""
    if variant == "given":
        return seq
    view = data / variant / seq.name
    if (view / "meta.yaml").exists():
        return view
    linked_view(seq, view, ("hand", "masks"))
    if variant == "no_masks":
        (view / "hand").symlink_to((seq / "hand").resolve())
    else:
        (view / "masks").symlink_to((seq / "masks").resolve())
        (view / "hand").mkdir()
        with np.load(seq / "hand" / "estimates.npz") as npz:
            np.savez(view / "hand" / "estimates.npz", joints=npz["joints"], valid=npz["valid"])
    return view


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_set_arguments(ap, "hand")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    ap.add_argument("--child", nargs=2, type=Path, metavar=("SEQ", "RUN"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(*args.child, args.override)
        return
    from egoaero.io import Sequence
    from egoaero.pipeline.score import hand_block

    args.data.mkdir(parents=True, exist_ok=True)
    report: dict = {"frames": args.frames, "sequences": args.sequences, "seed": args.seed,
                    "overrides": args.override, "variants": {}}
    for variant in args.variants:
        rows = []
        for i, spec in enumerate(args.sequences):
            name, motion = spec.split(":")
            seq = _variant(sequence(args.data, name, motion, False, args.seed + i, args.frames), variant, args.data)
            run = args.data / "runs" / "hand" / variant / seq.name
            overrides = sum((["-o", o] for o in args.override), [])
            wall, rss = run_child([sys.executable, str(Path(__file__).resolve()), "--child", str(seq), str(run),
                                   *overrides])
            metrics = hand_block(run, Sequence.open(seq), {})
            record = json.loads((run / "hand" / "stage.json").read_text())
            before, after = metrics["root_err_mm_before"], metrics["root_err_mm_after"]
            row = {"sequence": seq.name, **{k: round(v, 3) for k, v in metrics.items()},
                   "reduction": round(1.0 - after / before, 4), "fps": record.get("fps"),
                   "peak_rss_mb": round(rss, 1), "model": record["model"],
                   "corrected_frames": record["corrected_frames"], "inliers_median": record.get("inliers_median")}
            rows.append(row)
            print(json.dumps({"variant": variant, **row}), file=sys.stderr, flush=True)
        summary = {k: mean(rows, k) for k in ("root_err_mm_before", "root_err_mm_after", "mpjpe_mm", "fps")}
        summary["reduction"] = round(1.0 - summary["root_err_mm_after"] / summary["root_err_mm_before"], 4)
        summary["reduction_min"] = min(r["reduction"] for r in rows)
        summary["mpjpe_mm_max"] = max(r["mpjpe_mm"] for r in rows)
        summary["peak_rss_mb"] = max(r["peak_rss_mb"] for r in rows)
        report["variants"][variant] = {"summary": summary, "sequences": rows}
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
