"""meta.yaml and cam_K.txt of an `egoaero-seq/1` sequence: parsing, checking and formatting."""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import NDArray

from egoaero.io.errors import SequenceError

FORMAT = "egoaero-seq/1"
HANDS = ("right", "left")

__all__ = ["FORMAT", "SequenceMeta", "check_K", "format_K", "parse_K", "parse_meta", "read_K", "read_meta"]


def _positive_number(name: str, value: Any) -> float:
    # bool is an int in Python; `fps: yes` is a typo, not 1 fps.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return float(value)


def _optional_text(name: str, value: Any) -> str | None:
    if value is not None and not isinstance(value, str):
        raise ValueError(f"{name} must be text, got {type(value).__name__} {value!r} (quote it in YAML)")
    return value


@dataclass(frozen=True)
class SequenceMeta:
    """The contents of meta.yaml.

    Attributes:
        format: always ``"egoaero-seq/1"``.
        fps: frame rate of the recording, frames per second (> 0).
        depth_scale: metres per depth-PNG unit (> 0); 0.001 means depth is stored in millimetres.
        task: free-text task description, if known.
        hand: which hand performs the demonstration, ``"right"`` or ``"left"``.
        source: free text saying where the recording comes from.
    """

    format: str = FORMAT
    fps: float = 30.0
    depth_scale: float = 0.001
    task: str | None = None
    hand: Literal["right", "left"] = "right"
    source: str | None = None

    def __post_init__(self) -> None:
        if self.format != FORMAT:
            raise ValueError(f"format {self.format!r} is not supported (expected {FORMAT!r})")
        object.__setattr__(self, "fps", _positive_number("fps", self.fps))
        object.__setattr__(self, "depth_scale", _positive_number("depth_scale", self.depth_scale))
        if self.hand not in HANDS:
            raise ValueError(f"hand must be 'right' or 'left', got {self.hand!r}")
        _optional_text("task", self.task)
        _optional_text("source", self.source)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> SequenceMeta:
        """Builds meta from a parsed meta.yaml; absent keys take their defaults.

        Raises:
            ValueError: an unknown key (with the closest known one suggested) or a bad value.
        """
        known = [field.name for field in dataclasses.fields(cls)]
        for key in values:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else f" (known keys: {', '.join(known)})"
                raise ValueError(f"unknown key {key!r}{hint}")
        return cls(**values)

    def to_mapping(self) -> dict[str, Any]:
        """The meta.yaml mapping; optional text fields that are unset are left out."""
        values = dataclasses.asdict(self)
        return {key: value for key, value in values.items() if value is not None}


def parse_meta(text: str, path: Path) -> SequenceMeta:
    """Parses meta.yaml text; ``path`` is only used in error messages.

    Raises:
        SequenceError: invalid YAML, not a mapping, an unknown key or a bad value.
    """
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error)
        raise SequenceError(path, f"not valid YAML{where}: {problem}") from None
    if values is None:  # an empty meta.yaml means all defaults
        values = {}
    if not isinstance(values, dict):
        raise SequenceError(path, f"must be a mapping of key: value, got {type(values).__name__}")
    try:
        return SequenceMeta.from_mapping(values)
    except (ValueError, TypeError) as error:
        raise SequenceError(path, str(error)) from None


def read_meta(path: Path) -> SequenceMeta:
    """Reads meta.yaml; a missing file means all defaults (BundleSDF / FoundationPose folders have none)."""
    if not path.exists():
        return SequenceMeta()
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise SequenceError(path, f"unreadable ({error})") from None
    return parse_meta(text, path)


def parse_K(text: str, path: Path) -> NDArray[np.float64]:
    """Parses cam_K.txt: three lines of three whitespace-separated numbers.

    Returns:
        K: (3,3) float64 pinhole intrinsics in pixels, [[fx, s, cx], [0, fy, cy], [0, 0, 1]].

    Raises:
        SequenceError: not 3x3 numbers, or numbers `check_K` rejects.
    """
    rows = [line.split() for line in text.splitlines() if line.strip()]
    if len(rows) != 3 or any(len(row) != 3 for row in rows):
        seen = "x".join(str(len(row)) for row in rows) or "nothing"
        raise SequenceError(path, f"expected 3 lines of 3 numbers (3x3 intrinsics), got {len(rows)} line(s): {seen}")
    try:
        K = np.array([[float(value) for value in row] for row in rows], dtype=np.float64)
    except ValueError as error:
        raise SequenceError(path, f"expected numbers: {error}") from None
    try:
        return check_K(K)
    except ValueError as error:
        raise SequenceError(path, str(error)) from None


def check_K(K: NDArray[np.floating]) -> NDArray[np.float64]:
    """Checks (3,3) pinhole intrinsics in pixels and returns them as float64.

    Raises:
        ValueError: not (3,3), non-finite, non-positive focal lengths or a last row other than [0 0 1].
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"intrinsics must be 3x3, got shape {K.shape}")
    if not np.isfinite(K).all():
        raise ValueError("intrinsics hold NaN or infinity")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"focal lengths must be > 0, got fx={K[0, 0]:g} fy={K[1, 1]:g}")
    if not np.allclose(K[2], [0.0, 0.0, 1.0], rtol=0.0, atol=1e-9):
        raise ValueError(f"last row must be 0 0 1, got {' '.join(f'{v:g}' for v in K[2])}")
    return K


def read_K(path: Path) -> NDArray[np.float64]:
    """Reads cam_K.txt (see `parse_K`); it is required."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SequenceError(path, "missing (3x3 camera intrinsics are required)") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SequenceError(path, f"unreadable ({error})") from None
    return parse_K(text, path)


def format_K(K: NDArray[np.floating]) -> str:
    """cam_K.txt text for (3,3) intrinsics; repr precision so a round trip is exact."""
    return "".join(" ".join(repr(float(value)) for value in row) + "\n" for row in np.asarray(K, dtype=np.float64))
