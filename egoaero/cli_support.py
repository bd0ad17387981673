"""Shared by the CLI and the DVC stage scripts: user errors become one line and exit code 2."""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from typing import Callable, Iterator

from egoaero.config import ConfigError
from egoaero.io import SequenceError

USER_ERRORS = (SequenceError, ConfigError, FileExistsError, FileNotFoundError, KeyError, ValueError)


@contextmanager
def fail_on_user_error(command: str) -> Iterator[None]:
    """Turn a user error (bad input, bad config) into `egoaero <command>: <message>` on stderr and exit 2."""
    try:
        yield
    except USER_ERRORS as err:
        message = err.args[0] if isinstance(err, KeyError) and err.args else str(err)
        print(f"egoaero {command}: {message}", file=sys.stderr)
        raise SystemExit(2) from None


def progress_printer(label: str, every_s: float = 5.0) -> Callable[[int, int], None]:
    """A progress callback printing `label: i/n (rate)` to stderr at most every `every_s` seconds."""
    start = last = time.perf_counter()

    def report(i: int, n: int) -> None:
        nonlocal last
        now = time.perf_counter()
        if i == n or now - last >= every_s:
            last = now
            rate = i / max(now - start, 1e-9)
            print(f"{label}: {i}/{n} frames ({rate:.1f}/s)", file=sys.stderr, flush=True)

    return report


def stage_script(name: str, description: str | None = None) -> None:
    """The body of a DVC stage script `stages/<name>.py SEQUENCE RUN`: run that one stage with params.yaml."""
    import argparse
    from pathlib import Path

    from egoaero.config import load_params
    from egoaero.pipeline import run_stage

    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("sequence", type=Path)
    ap.add_argument("run", type=Path)
    args = ap.parse_args()
    with fail_on_user_error(name):
        run_stage(name, args.sequence, args.run, load_params())
