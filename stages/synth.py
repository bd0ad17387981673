"""DVC stage `synth`: generate one embedded demo sequence (see conf/data: synth_sequences)."""

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from egoaero.cli_support import fail_on_user_error, progress_printer
from egoaero.config import load_params
from egoaero.pipeline.synth import synth_named

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--name", required=True)
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args()
    with fail_on_user_error("synth"):
        report = synth_named(load_params(), args.name, args.out, progress=progress_printer(f"synth {args.name}"))
    json.dump(asdict(report), sys.stdout, indent=1)
    print()
