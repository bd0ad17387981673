"""gt/: optional ground truth of a sequence, loaded lazily and checked on load."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from egoaero.io.errors import SequenceError
from egoaero.io.hand_estimates import NUM_JOINTS, bool_like

__all__ = ["GT_ARRAYS", "GroundTruth", "check_gt_array"]

OBJECT_MESH = "object_mesh.obj"

# The arrays the contract names: shape after the leading T (None = any length) and what the values must be.
GT_ARRAYS: dict[str, tuple[tuple[int | None, ...], str]] = {
    "camera_poses": ((4, 4), "rigid"),
    "object_poses": ((4, 4), "rigid"),
    "hand_joints": ((NUM_JOINTS, 3), "finite"),
    "hand_vertices": ((None, 3), "finite"),
    "contacts": ((5,), "bool"),
}

# Annotations are often stored as float32; this is loose enough for that and still catches scaled or
# transposed matrices.
_RIGID_ATOL = 1e-3


def _check_rigid(name: str, poses: NDArray[np.float64]) -> None:
    bottom = np.abs(poses[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
    R = poses[:, :3, :3]
    orthonormal = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
    determinant = np.linalg.det(R)
    bad = np.flatnonzero((bottom > 1e-6) | (orthonormal > _RIGID_ATOL) | (determinant <= 0))
    if bad.size:
        i = int(bad[0])
        why = (
            "last row is not 0 0 0 1"
            if bottom[i] > 1e-6
            else f"rotation is not orthonormal (max |R^T R - I| = {orthonormal[i]:.3g})"
            if orthonormal[i] > _RIGID_ATOL
            else "rotation is a reflection (det < 0)"
        )
        raise ValueError(f"{name}[{i}] is not a rigid 4x4 transform: {why}")


def check_gt_array(name: str, array: NDArray[np.generic], num_frames: int) -> NDArray[np.generic]:
    """Checks one of the contract's gt arrays (see `GT_ARRAYS`); other names pass through unchanged.

    Returns:
        the array as float64, or bool for ``contacts``.

    Raises:
        ValueError: wrong shape (T = ``num_frames``), non-finite values, a non-rigid pose or non-bool contacts.
    """
    if name not in GT_ARRAYS:
        return array
    trailing, kind = GT_ARRAYS[name]
    expected = (num_frames, *trailing)
    shape = array.shape
    if len(shape) != len(expected) or any(e is not None and e != s for e, s in zip(expected, shape)):
        text = "(" + ", ".join("V" if e is None else str(e) for e in expected) + ")"
        raise ValueError(f"has shape {shape}; expected {text} (T = {num_frames}, the number of frames)")
    if kind == "bool":
        return bool_like(name, array)
    if array.dtype.kind not in "iuf":
        raise ValueError(f"must be numeric, got dtype {array.dtype}")
    values = array.astype(np.float64)
    finite = np.isfinite(values.reshape(num_frames, -1)).all(axis=1)
    if not finite.all():
        raise ValueError(f"NaN/inf in {int((~finite).sum())} frame(s) (first: frame {int(np.argmin(finite))})")
    if kind == "rigid":
        _check_rigid(name, values)
    return values


class GroundTruth:
    """Lazy reader of a sequence's gt/ folder; each array is loaded, checked and cached on first use.

    Arrays are returned read-only because the cache shares them between callers.
    """

    def __init__(self, directory: str | Path, num_frames: int) -> None:
        self.directory = Path(directory)
        self.num_frames = num_frames
        self._cache: dict[str, NDArray[np.generic]] = {}

    @property
    def names(self) -> list[str]:
        """Names of the .npy arrays in gt/, sorted (``load(name)`` reads any of them)."""
        return sorted(path.stem for path in self.directory.glob("*.npy") if not path.name.startswith("."))

    def path(self, name: str) -> Path:
        """gt/<name>.npy."""
        return self.directory / f"{name}.npy"

    def load(self, name: str) -> NDArray[np.generic]:
        """Loads gt/<name>.npy; the contract's arrays are checked first (see `check_gt_array`).

        Raises:
            SequenceError: the file is missing, unreadable, or fails its check.
        """
        if name not in self._cache:
            path = self.path(name)
            try:
                with open(path, "rb") as handle:
                    array = np.load(handle, allow_pickle=False)
                if not isinstance(array, np.ndarray):  # a .npz archive under a .npy name
                    raise SequenceError(path, "not a .npy array (it is an .npz archive)")
            except FileNotFoundError:
                raise SequenceError(path, "missing") from None
            except (OSError, ValueError, EOFError) as error:
                raise SequenceError(path, f"unreadable as .npy ({error})") from None
            try:
                array = check_gt_array(name, array, self.num_frames)
            except ValueError as error:
                raise SequenceError(path, str(error)) from None
            array.setflags(write=False)
            self._cache[name] = array
        return self._cache[name]

    def _optional(self, name: str) -> NDArray[np.generic] | None:
        return self.load(name) if self.path(name).exists() else None

    @property
    def camera_poses(self) -> NDArray[np.float64] | None:
        """(T,4,4) camera-to-world poses, metres; None when gt/camera_poses.npy is absent."""
        return self._optional("camera_poses")

    @property
    def object_poses(self) -> NDArray[np.float64] | None:
        """(T,4,4) object-to-camera poses (object frame to camera frame), metres; None when absent."""
        return self._optional("object_poses")

    @property
    def hand_joints(self) -> NDArray[np.float64] | None:
        """(T,21,3) hand joints in MANO order, camera frame, metres; None when absent."""
        return self._optional("hand_joints")

    @property
    def hand_vertices(self) -> NDArray[np.float64] | None:
        """(T,V,3) hand mesh vertices, camera frame, metres; None when absent."""
        return self._optional("hand_vertices")

    @property
    def contacts(self) -> NDArray[np.bool_] | None:
        """(T,5) bool, whether each finger (thumb, index, middle, ring, little) touches the object; None when absent."""
        return self._optional("contacts")

    @property
    def object_mesh(self) -> Path | None:
        """Path of gt/object_mesh.obj (object frame, metres), or None when absent."""
        path = self.directory / OBJECT_MESH
        return path if path.exists() else None
