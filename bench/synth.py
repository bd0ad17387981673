"""Benchmark of the synthetic generator: seconds per frame, bytes per 100 frames, peak RSS (JSON)."""

import argparse
import json
import resource
import sys
import tempfile
from dataclasses import asdict
from pathlib import Path

from egoaero.config import compose
from egoaero.pipeline.synth import synth_config
from egoaero.synth.generate import SynthPipeline

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--object", default="mug")
    ap.add_argument("--motion", default="pick_place")
    ap.add_argument("--hard", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        report = SynthPipeline(synth_config(compose(), args.frames), seed=args.seed, motion=args.motion,
                               hard=args.hard, object_name=args.object).run(Path(tmp) / "seq")
    out = asdict(report)
    out["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    json.dump(out, sys.stdout, indent=1)
    print()
