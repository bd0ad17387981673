"""Atomic writes: a temp sibling is written in full, then renamed over the final path.

A reader (or DVC, caching a stage's outputs) therefore sees either the old file or the complete new one, never a
partial one, even if the writing process is killed. Temp siblings are hidden names next to the final path so the
rename never crosses a filesystem; a SIGKILL can leave one behind (``.<name>.tmp-<random>``), never a partial
final path. Single files are fsynced before the rename so a power cut does not leave an empty file either.
"""

from __future__ import annotations

import errno
import json
import math
import os
import secrets
import shutil
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from egoaero.io._images import encode_png

__all__ = [
    "atomic_directory",
    "atomic_save_npy",
    "atomic_save_npz",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_png",
    "atomic_write_text",
]


def _temp_sibling(final: Path, kind: str) -> Path:
    return final.with_name(f".{final.name}.{kind}-{secrets.token_hex(4)}")


@contextmanager
def _atomic_file(path: str | Path) -> Iterator[BinaryIO]:
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    while True:
        temp = _temp_sibling(final, "tmp")
        try:
            # Plain open (not mkstemp) so the file gets the umask's permissions, not mkstemp's 0600.
            handle = open(temp, "xb")  # noqa: SIM115 - closed below, before the rename
            break
        except FileExistsError:
            continue
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temp, final)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` atomically, creating parent directories."""
    with _atomic_file(path) as handle:
        handle.write(data)


def atomic_write_text(path: str | Path, text: str, encoding: str = "utf-8") -> None:
    """Writes ``text`` to ``path`` atomically, creating parent directories."""
    atomic_write_bytes(path, text.encode(encoding))


def _json_default(value: Any) -> Any:
    # Metrics are often NumPy scalars or small arrays; write them as the plain numbers they are.
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def _first_non_finite(value: Any, where: str) -> str | None:
    value = _json_default(value) if isinstance(value, (np.generic, np.ndarray)) else value
    if isinstance(value, float) and not math.isfinite(value):
        return f"{where or '<root>'} = {value}"
    if isinstance(value, Mapping):
        items: Any = ((f"{where}.{key}" if where else str(key), item) for key, item in value.items())
    elif isinstance(value, (list, tuple)):
        items = ((f"{where}[{index}]", item) for index, item in enumerate(value))
    else:
        return None
    for child_where, child in items:
        found = _first_non_finite(child, child_where)
        if found is not None:
            return found
    return None


def atomic_write_json(path: str | Path, obj: Any) -> None:
    """Writes ``obj`` as JSON (sorted keys, indent 2, trailing newline) atomically.

    NumPy scalars and arrays are written as plain numbers and lists.

    Raises:
        ValueError: ``obj`` holds NaN or infinity (JSON has no such numbers); the message names the key.
    """
    try:
        text = json.dumps(obj, sort_keys=True, indent=2, allow_nan=False, default=_json_default)
    except ValueError:
        where = _first_non_finite(obj, "")
        raise ValueError(f"{path}: cannot write a non-finite number to JSON ({where})") from None
    atomic_write_text(path, text + "\n")


def atomic_save_npy(path: str | Path, array: ArrayLike) -> None:
    """Saves one array as ``.npy`` atomically (no pickled objects)."""
    with _atomic_file(path) as handle:
        np.save(handle, np.asarray(array), allow_pickle=False)


def atomic_save_npz(path: str | Path, /, **arrays: ArrayLike) -> None:
    """Saves named arrays as a compressed ``.npz`` atomically; the name is used as given (no ``.npz`` added)."""
    with _atomic_file(path) as handle:
        np.savez_compressed(handle, **{name: np.asarray(array) for name, array in arrays.items()})


def atomic_write_png(path: str | Path, image: NDArray[np.generic]) -> None:
    """Writes a PNG atomically.

    Args:
        image: (H,W) grey, (H,W,3) RGB or (H,W,4) RGBA, uint8 or uint16 (channel order RGB, not OpenCV's BGR);
            a bool (H,W) mask is written as 0/255.
    """
    atomic_write_bytes(path, encode_png(image))


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _replace_with_directory(temp: Path, final: Path) -> None:
    try:
        os.replace(temp, final)  # enough when final is absent or an empty directory
        return
    except OSError as error:
        if error.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR, errno.EISDIR):
            raise
    # POSIX cannot rename a directory over a non-empty one: move the old one aside first. For the instant between
    # the two renames final is absent, never partial.
    old = _temp_sibling(final, "old")
    os.replace(final, old)
    try:
        os.replace(temp, final)
    except BaseException:
        os.replace(old, final)
        raise
    _remove(old)


@contextmanager
def atomic_directory(final_path: str | Path) -> Iterator[Path]:
    """Builds a directory in a temp sibling and renames it to ``final_path`` on a clean exit.

    Yields:
        the temp directory to fill (same parent as ``final_path``).

    On a clean exit an existing ``final_path`` (file or directory) is replaced and removed. On an exception the
    temp directory is deleted and a previous ``final_path`` is left untouched.
    """
    final = Path(final_path)
    final.parent.mkdir(parents=True, exist_ok=True)
    while True:
        temp = _temp_sibling(final, "tmp")
        try:
            temp.mkdir()
            break
        except FileExistsError:
            continue
    try:
        yield temp
        _replace_with_directory(temp, final)
    except BaseException:
        _remove(temp)
        raise
