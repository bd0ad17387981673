"""DVC stage `score`: the ground-truth comparison behind `egoaero eval` (metrics contract JSON)."""

import argparse
from pathlib import Path

from egoaero.cli_support import fail_on_user_error
from egoaero.config import load_params
from egoaero.io import atomic_write_json
from egoaero.pipeline import outputs
from egoaero.pipeline.score import score

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("sequence", type=Path)
    ap.add_argument("run", type=Path)
    args = ap.parse_args()
    with fail_on_user_error("score"):
        atomic_write_json(args.run / outputs.METRICS, score(args.sequence, args.run, load_params()))
