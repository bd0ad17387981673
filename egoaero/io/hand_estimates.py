"""hand/estimates.npz: a hand estimator's per-frame output, in the camera frame."""

from __future__ import annotations

import difflib
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from egoaero.io.errors import SequenceError

NUM_JOINTS = 21

__all__ = ["HandEstimates", "NUM_JOINTS", "bool_like", "load_hand_estimates"]

# Each array's shape after its leading T (frames); None is any length.
_OPTIONAL: dict[str, tuple[int | None, ...]] = {
    "vertices": (None, 3),
    "mano_pose": (48,),
    "mano_betas": (10,),
    "mano_transl": (3,),
}
_TRAILING: dict[str, tuple[int | None, ...]] = {"joints": (NUM_JOINTS, 3), "valid": (), **_OPTIONAL}


def bool_like(name: str, values: NDArray[np.generic]) -> NDArray[np.bool_]:
    """``values`` as bool; accepts bool or numbers that are all 0 or 1 (estimators often write 0/1 floats).

    Raises:
        ValueError: another dtype, or a value other than 0 and 1.
    """
    array = np.asarray(values)
    if array.dtype == np.bool_:
        return array
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be bool (or 0/1), got dtype {array.dtype}")
    bad = ~np.isin(array, (0, 1))
    if bad.any():
        raise ValueError(f"{name} must be bool (or 0/1), got the value {array[bad].flat[0].item()!r}")
    return array.astype(bool)


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("V" if size is None else str(size) for size in shape) + (",)" if len(shape) == 1 else ")")


@dataclass(frozen=True, eq=False)
class HandEstimates:
    """A hand estimator's output for T frames, in the camera frame (OpenCV: x right, y down, z forward), metres.

    Attributes:
        joints: (T,21,3) float64, 3D joints in MANO joint order, camera frame, metres. Frames not marked valid
            may hold anything (NaN included).
        valid: (T,) bool, frames where the estimator found the hand.
        vertices: optional (T,V,3) float64 mesh vertices, camera frame, metres (V = 778 for MANO).
        mano_pose: optional (T,48) float64 axis-angle MANO pose, radians (global orientation first, 16x3).
        mano_betas: optional (T,10) float64 MANO shape coefficients.
        mano_transl: optional (T,3) float64 MANO translation, camera frame, metres.

    Raises:
        ValueError: wrong shapes, ``valid`` not bool-like, or NaN/inf in a frame marked valid.
    """

    joints: NDArray[np.float64]
    valid: NDArray[np.bool_]
    vertices: NDArray[np.float64] | None = None
    mano_pose: NDArray[np.float64] | None = None
    mano_betas: NDArray[np.float64] | None = None
    mano_transl: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        joints = _float_array("joints", self.joints)
        T = joints.shape[0] if joints.ndim else 0
        _raise_on_shape("joints", joints.shape, T)
        valid = np.asarray(self.valid)
        _raise_on_shape("valid", valid.shape, T, f"T = {T} as in joints")
        valid = bool_like("valid", valid)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "valid", valid)
        _check_finite_where_valid("joints", joints, valid)
        for name in _OPTIONAL:
            value = getattr(self, name)
            if value is None:
                continue
            array = _float_array(name, value)
            _raise_on_shape(name, array.shape, T, f"T = {T} as in joints")
            _check_finite_where_valid(name, array, valid)
            object.__setattr__(self, name, array)

    @property
    def num_frames(self) -> int:
        """T, the number of frames."""
        return int(self.joints.shape[0])

    def arrays(self) -> dict[str, NDArray[np.generic]]:
        """The arrays present, by the names hand/estimates.npz stores them under."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


def _float_array(name: str, value: object) -> NDArray[np.float64]:
    array = np.asarray(value)
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be numeric, got dtype {array.dtype}")
    return array.astype(np.float64)


def _check_finite_where_valid(name: str, array: NDArray[np.float64], valid: NDArray[np.bool_]) -> None:
    finite = np.isfinite(array.reshape(array.shape[0], -1)).all(axis=1)
    bad = np.flatnonzero(valid & ~finite)
    if bad.size:
        raise ValueError(
            f"{name} has NaN/inf in {bad.size} frame(s) marked valid (first: frame {bad[0]}); "
            "mark them invalid or fill them"
        )


def load_hand_estimates(path: Path, num_frames: int | None = None) -> HandEstimates:
    """Reads hand/estimates.npz.

    Args:
        num_frames: the sequence's frame count T; when given, every array must have T frames.

    Raises:
        SequenceError: unreadable, missing ``joints`` or ``valid``, an unknown array, or a bad shape or value.
    """
    try:
        # Our own handle: np.load leaks the one it opens when a file looks like a zip but is not one.
        with open(path, "rb") as handle:
            loaded = np.load(handle, allow_pickle=False)
            if not isinstance(loaded, np.lib.npyio.NpzFile):
                raise SequenceError(path, "not an .npz archive (it holds a single .npy array)")
            with loaded as npz:
                arrays = {name: npz[name] for name in npz.files}
    except FileNotFoundError:
        raise SequenceError(path, "missing") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise SequenceError(path, f"unreadable as .npz ({error})") from None
    known = [f.name for f in fields(HandEstimates)]
    for required in ("joints", "valid"):
        if required not in arrays:
            raise SequenceError(path, f"no '{required}' array (holds: {', '.join(sorted(arrays)) or 'nothing'})")
    for name in sorted(arrays):
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"known: {', '.join(known)}"
            raise SequenceError(path, f"unknown array {name!r} ({hint})")
    try:
        if num_frames is not None:
            for name in known:
                if name in arrays:
                    _raise_on_shape(name, arrays[name].shape, num_frames, f"T = {num_frames}, the number of frames")
        return HandEstimates(**arrays)
    except ValueError as error:
        raise SequenceError(path, str(error)) from None


def _raise_on_shape(name: str, shape: tuple[int, ...], T: int, why: str = "") -> None:
    expected = (T, *_TRAILING[name])
    if len(shape) == len(expected) and all(e is None or e == s for e, s in zip(expected, shape)):
        return
    raise ValueError(f"{name} has shape {shape}; expected {_shape_text(expected)}" + (f" ({why})" if why else ""))
