"""DVC stage `ingest`: validate a recording and write its manifest into the run layout."""

import argparse
from pathlib import Path

from egoaero.cli_support import fail_on_user_error
from egoaero.config import load_params
from egoaero.pipeline import run_sequence

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("sequence", type=Path)
    ap.add_argument("run", type=Path)
    args = ap.parse_args()
    with fail_on_user_error("ingest"):
        run_sequence(args.sequence, args.run, load_params(), until="ingest")
