"""The demo file: `demo.npz` (arrays) beside `demo.json` (header), written atomically; see docs/demo_format.md."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from egoaero.demo.assemble import FORMAT, Demo
from egoaero.io.atomic import atomic_save_npz, atomic_write_json
from egoaero.io.errors import SequenceError


def write_demo(npz_path: Path, json_path: Path, demo: Demo) -> None:
    atomic_save_npz(npz_path, **demo.arrays())
    atomic_write_json(json_path, demo.header)


def read_demo(npz_path: Path, json_path: Path | None = None) -> Demo:
    """Reads a demo written by `write_demo` (the header from demo.json beside it by default).

    Raises:
        SequenceError: a file missing or unreadable, a missing array, another format or inconsistent frames.
    """
    json_path = npz_path.with_suffix(".json") if json_path is None else json_path
    try:
        header = json.loads(json_path.read_text())
    except FileNotFoundError:
        raise SequenceError(json_path, "missing (the demo's header)") from None
    except (OSError, ValueError) as err:
        raise SequenceError(json_path, f"unreadable as JSON ({err})") from None
    if header.get("format") != FORMAT:
        raise SequenceError(json_path, f"format is {header.get('format')!r}; expected {FORMAT!r}")
    try:
        with open(npz_path, "rb") as handle, np.load(handle, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except FileNotFoundError:
        raise SequenceError(npz_path, "missing") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise SequenceError(npz_path, f"unreadable as .npz ({err})") from None
    missing = [name for name in Demo.ARRAYS if name not in arrays]
    if missing:
        raise SequenceError(npz_path, f"missing array(s) {', '.join(missing)}")
    T = int(header.get("frames", -1))
    for name in ("hand_vertices", "hand_joints", "hand_valid", "object_poses", "object_valid", "camera_poses"):
        if len(arrays[name]) != T:
            raise SequenceError(npz_path, f"{name} has {len(arrays[name])} frames; the header says {T}")
    return Demo(**{name: arrays[name] for name in Demo.ARRAYS}, header=header)
