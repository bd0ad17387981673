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
