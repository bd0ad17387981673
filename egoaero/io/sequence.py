"""Reader and writer of the `egoaero-seq/1` sequence folder (see DESIGN.md, "Sequence contract").

Layout, compatible with BundleSDF / FoundationPose folders::

    meta.yaml                 optional; defaults when absent (see SequenceMeta)
    cam_K.txt                 3x3 intrinsics
    rgb/<stem>.png|jpg        8-bit colour; stems sort in time order
    depth/<stem>.png          16-bit, depth_scale metres per unit, 0 = invalid
    masks/object/<stem>.png   optional (or BundleSDF's masks/<stem>.png); non-zero = in mask
    masks/hand/<stem>.png     optional
    hand/estimates.npz        optional, see HandEstimates
    gt/                       optional, see GroundTruth

Images are decoded lazily, one frame per call, so a long recording never has to fit in memory.
"""

from __future__ import annotations

import operator
import os
import re
import shutil
import weakref
from functools import cached_property
from pathlib import Path
from types import TracebackType
from typing import Literal

import numpy as np
import trimesh
import yaml
from numpy.typing import NDArray

from egoaero.io._images import bgr_to_rgb, encode_png, mask_to_bool, read_image
from egoaero.io.atomic import atomic_directory
from egoaero.io.errors import SequenceError
from egoaero.io.ground_truth import GT_ARRAYS, OBJECT_MESH, GroundTruth, check_gt_array
from egoaero.io.hand_estimates import HandEstimates, bool_like, load_hand_estimates
from egoaero.io.meta import SequenceMeta, check_K, format_K, read_K, read_meta

__all__ = [
    "MASK_KINDS",
    "GroundTruth",
    "HandEstimates",
    "MaskKind",
    "Sequence",
    "SequenceMeta",
    "SequenceWriter",
    "depth_to_units",
]

MaskKind = Literal["object", "hand"]
MASK_KINDS: tuple[MaskKind, ...] = ("object", "hand")
RGB_SUFFIXES = (".png", ".jpg", ".jpeg")
HAND_ESTIMATES = Path("hand") / "estimates.npz"


def _size_text(width: int, height: int) -> str:
    return f"{width}x{height} (WxH)"


def _list_images(directory: Path, suffixes: tuple[str, ...], ignore_case: bool = False) -> dict[str, Path]:
    """stem -> file for the images directly in ``directory`` (hidden files skipped); sorted by stem."""
    found: dict[str, Path] = {}
    try:
        entries = list(os.scandir(directory))
    except OSError as error:
        raise SequenceError(directory, f"unreadable folder ({error.strerror or error})") from None
    for entry in entries:
        path = Path(entry.path)
        suffix = path.suffix.lower() if ignore_case else path.suffix
        if entry.name.startswith(".") or suffix not in suffixes or not entry.is_file():
            continue
        if path.stem in found:
            raise SequenceError(path, f"two files for frame {path.stem!r} (also {found[path.stem].name})")
        found[path.stem] = path
    return dict(sorted(found.items()))


def _mask_directories(root: Path) -> dict[MaskKind, Path]:
    masks = root / "masks"
    if not masks.is_dir():
        return {}
    layered = {kind: masks / kind for kind in MASK_KINDS if (masks / kind).is_dir()}
    if layered:
        return layered
    # BundleSDF / FoundationPose keep object masks directly in masks/. An empty masks/ says nothing, so it
    # counts as no masks rather than as "the object was missed in every frame".
    if _list_images(masks, (".png",)):
        return {"object": masks}
    return {}


class Sequence:
    """A sequence folder opened for reading. Cheap to open: only meta.yaml, cam_K.txt and listings are read.

    Attributes:
        path: the sequence directory.
        meta: meta.yaml's contents (defaults when the file is absent).
        K: (3,3) float64 camera intrinsics, pixels.
        stems: frame names in time order (from rgb/).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise SequenceError(self.path, "not a directory" if self.path.exists() else "does not exist")
        self.meta: SequenceMeta = read_meta(self.path / "meta.yaml")
        self.K: NDArray[np.float64] = read_K(self.path / "cam_K.txt")
        rgb_dir, depth_dir = self.path / "rgb", self.path / "depth"
        for directory in (rgb_dir, depth_dir):
            if not directory.is_dir():
                raise SequenceError(directory, "missing (a sequence needs rgb/ and depth/ folders)")
        self._rgb_files = _list_images(rgb_dir, RGB_SUFFIXES, ignore_case=True)
        if not self._rgb_files:
            raise SequenceError(rgb_dir, "no frames (expected rgb/<stem>.png or .jpg files)")
        self.stems: tuple[str, ...] = tuple(self._rgb_files)
        depth_stems = set(_list_images(depth_dir, (".png",)))
        for stem, rgb_file in self._rgb_files.items():
            if stem not in depth_stems:
                raise SequenceError(depth_dir / f"{stem}.png", f"missing (rgb/{rgb_file.name} has no depth)")
        self._mask_dirs = _mask_directories(self.path)
        self._mask_stems = {kind: set(_list_images(d, (".png",))) for kind, d in self._mask_dirs.items()}

    @classmethod
    def open(cls, path: str | Path) -> Sequence:
        """Opens a sequence folder.

        Raises:
            SequenceError: the folder, meta.yaml, cam_K.txt or the rgb/ and depth/ listings break the contract.
        """
        return cls(path)

    def __repr__(self) -> str:
        return f"Sequence({str(self.path)!r}, frames={self.num_frames})"

    def __len__(self) -> int:
        return self.num_frames

    @property
    def num_frames(self) -> int:
        """T, the number of frames."""
        return len(self.stems)

    @cached_property
    def image_size(self) -> tuple[int, int]:
        """(W, H) in pixels, from the first colour frame; every frame must have it."""
        height, width = self._decode_rgb(0).shape[:2]
        return width, height

    def _index(self, i: int) -> int:
        index = operator.index(i)
        if not -self.num_frames <= index < self.num_frames:
            raise IndexError(f"frame {index} out of range for {self.num_frames} frames")
        return index % self.num_frames

    def rgb_path(self, i: int) -> Path:
        """rgb/<stem>.png|jpg of frame i."""
        return self._rgb_files[self.stems[self._index(i)]]

    def depth_path(self, i: int) -> Path:
        """depth/<stem>.png of frame i."""
        return self.path / "depth" / f"{self.stems[self._index(i)]}.png"

    def _decode_rgb(self, i: int) -> NDArray[np.uint8]:
        path = self.rgb_path(i)
        image = read_image(path)
        if image.dtype != np.uint8:
            raise SequenceError(path, f"colour must be 8-bit, saw {image.dtype}")
        if image.ndim == 3 and image.shape[2] not in (3, 4):
            raise SequenceError(path, f"colour must have 3 channels, saw {image.shape[2]}")
        return image

    def _check_size(self, path: Path, image: NDArray[np.generic], reference: str) -> None:
        height, width = image.shape[:2]
        if (width, height) != self.image_size:
            raise SequenceError(
                path, f"size {_size_text(width, height)} differs from {reference} {_size_text(*self.image_size)}"
            )

    def rgb(self, i: int) -> NDArray[np.uint8]:
        """Frame i's colour image, (H,W,3) uint8 RGB (grey images are replicated, alpha is dropped).

        Raises:
            SequenceError: the file is unreadable, truncated, not 8-bit, or not the first frame's size.
        """
        image = self._decode_rgb(i)
        self._check_size(self.rgb_path(i), image, f"rgb/{self.rgb_path(0).name}'s size")
        return bgr_to_rgb(image)

    def depth(self, i: int) -> NDArray[np.float32]:
        """Frame i's depth, (H,W) float32 metres along the camera z axis; 0 = invalid.

        Raises:
            SequenceError: the file is unreadable, truncated, not 16-bit single-channel, or not the colour size.
        """
        path = self.depth_path(i)
        image = read_image(path)
        if image.ndim != 2:
            raise SequenceError(path, f"depth must be single-channel 16-bit, saw {image.shape[2]} channels")
        if image.dtype != np.uint16:
            bits = image.dtype.itemsize * 8
            raise SequenceError(path, f"depth must be 16-bit, saw {bits}-bit ({image.dtype})")
        self._check_size(path, image, "the colour size")
        return image.astype(np.float32) * np.float32(self.meta.depth_scale)

    def has_masks(self, kind: MaskKind) -> bool:
        """Whether the sequence has a given-mask folder of this kind."""
        return kind in self._mask_dirs

    def mask_dir(self, kind: MaskKind) -> Path | None:
        """The given-mask folder of this kind (masks/object/, masks/hand/, or BundleSDF's masks/), or None."""
        return self._mask_dirs.get(kind)

    def mask_path(self, kind: MaskKind, i: int) -> Path | None:
        """The mask file of frame i (it may not exist: a missed frame), or None without a mask folder."""
        directory = self._mask_dirs.get(kind)
        return None if directory is None else directory / f"{self.stems[self._index(i)]}.png"

    def mask(self, kind: MaskKind, i: int) -> NDArray[np.bool_] | None:
        """Frame i's given mask, (H,W) bool; None when the sequence has no mask folder of this kind.

        A frame whose file is absent from a present mask folder is a missed frame: its mask is all False.

        Raises:
            SequenceError: the mask file is unreadable or not the colour size.
        """
        if kind not in MASK_KINDS:
            raise ValueError(f"mask kind must be one of {MASK_KINDS}, got {kind!r}")
        path = self.mask_path(kind, i)
        if path is None:
            return None
        if self.stems[self._index(i)] not in self._mask_stems[kind]:
            return np.zeros(self.image_size[::-1], dtype=bool)
        image = read_image(path)
        self._check_size(path, image, "the colour size")
        return mask_to_bool(image)

    def object_mask(self, i: int) -> NDArray[np.bool_] | None:
        """Frame i's given object mask (H,W) bool, all False for a missed frame; None without masks/object/."""
        return self.mask("object", i)

    def hand_mask(self, i: int) -> NDArray[np.bool_] | None:
        """Frame i's given hand mask (H,W) bool, all False for a missed frame; None without masks/hand/."""
        return self.mask("hand", i)

    def hand_estimates(self) -> HandEstimates | None:
        """hand/estimates.npz (camera frame, metres), checked against the frame count; None when absent.

        Raises:
            SequenceError: the file is unreadable or its arrays break the contract.
        """
        path = self.path / HAND_ESTIMATES
        return load_hand_estimates(path, self.num_frames) if path.exists() else None

    @cached_property
    def gt(self) -> GroundTruth | None:
        """Lazy accessor of gt/ (see GroundTruth); None when the sequence has no gt/ folder."""
        directory = self.path / "gt"
        return GroundTruth(directory, self.num_frames) if directory.is_dir() else None


_STEM = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_GT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def depth_to_units(depth: NDArray[np.floating], depth_scale: float) -> NDArray[np.uint16]:
    """Metres -> depth-PNG units: rounded to the nearest unit; non-finite, <= 0 or beyond uint16 become 0 (invalid).

    Args:
        depth: (H,W) metres along the camera z axis; 0 = invalid.
        depth_scale: metres per unit.
    """
    units = np.rint(np.asarray(depth, dtype=np.float64) / depth_scale)
    # Depth beyond what 16 bits can hold is dropped, not clipped: a clipped value would be a wrong valid depth.
    keep = np.isfinite(units) & (units > 0) & (units <= np.iinfo(np.uint16).max)
    return np.where(keep, units, 0).astype(np.uint16)


class _Aborted(Exception):
    pass


class SequenceWriter:
    """Writes a whole sequence into a temp directory and renames it into place on `commit`.

    A writer that is killed, raises or is aborted leaves nothing at ``path``. Use it as a context manager
    (commit on a clean exit, abort on an exception) or call `commit` / `abort` yourself::

        with SequenceWriter(out, SequenceMeta(fps=30.0)) as writer:
            writer.write_K(K)
            for stem, rgb, depth in frames:
                writer.write_frame(stem, rgb, depth)

    Args:
        path: the sequence directory to create.
        meta: meta.yaml's contents (or call `write_meta` before the first frame).
        overwrite: replace an existing ``path`` on commit; without it an existing path is an error up front.
    """

    def __init__(self, path: str | Path, meta: SequenceMeta | None = None, *, overwrite: bool = False) -> None:
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path}: already exists (pass overwrite=True to replace it)")
        self._meta = meta if meta is not None else SequenceMeta()
        self._K: NDArray[np.float64] | None = None
        self._stems: list[str] = []
        self._stem_set: set[str] = set()
        self._size: tuple[int, int] | None = None  # (W, H)
        self._hand_frames: int | None = None
        self._gt_frames: dict[str, int] = {}
        self._directory = atomic_directory(self.path)
        self._temp = self._directory.__enter__()
        # A writer dropped without commit or abort (or a crash outside `with`) still cleans its temp dir.
        self._cleanup = weakref.finalize(self, shutil.rmtree, str(self._temp), True)
        self._done = False

    def __enter__(self) -> SequenceWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        if self._done:
            return
        if error is None:
            self.commit()
        else:
            self._finish(error)

    @property
    def num_frames(self) -> int:
        """Frames written so far."""
        return len(self._stems)

    def _check_open(self) -> None:
        if self._done:
            raise RuntimeError(f"{self.path}: the writer was already committed or aborted")

    def write_meta(self, meta: SequenceMeta) -> None:
        """Sets meta.yaml's contents (written on commit). depth_scale cannot change once frames are written."""
        self._check_open()
        if self._stems and meta.depth_scale != self._meta.depth_scale:
            raise ValueError("depth_scale cannot change after frames were written with the old one")
        self._meta = meta

    def write_K(self, K: NDArray[np.floating]) -> None:
        """Sets the (3,3) camera intrinsics in pixels (written to cam_K.txt on commit)."""
        self._check_open()
        self._K = check_K(K)

    def write_frame(self, stem: str, rgb: NDArray[np.uint8], depth: NDArray[np.floating]) -> None:
        """Writes rgb/<stem>.png and depth/<stem>.png.

        Args:
            stem: the frame's name, e.g. ``f"{i:06d}"``; stems must be written in increasing (sorted) order.
            rgb: (H,W,3) uint8 RGB.
            depth: (H,W) metres along the camera z axis, 0 = invalid; stored as uint16 units of
                meta.depth_scale (see `depth_to_units`).
        """
        self._check_open()
        if not _STEM.fullmatch(stem):
            raise ValueError(f"stem {stem!r} must be letters, digits, '_', '-' or '.', not starting with '.'")
        if self._stems and stem <= self._stems[-1]:
            raise ValueError(
                f"stem {stem!r} does not sort after {self._stems[-1]!r}; stems must sort in time order "
                "(zero-pad numbers, e.g. f'{i:06d}')"
            )
        rgb = np.asarray(rgb)
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"rgb must be (H,W,3) uint8, got {rgb.shape} {rgb.dtype}")
        depth = np.asarray(depth)
        if depth.dtype.kind != "f":
            # Integer depth is almost always raw sensor units; read as metres it would all become invalid.
            raise ValueError(f"depth must be float metres, got {depth.dtype} (multiply raw units by their scale)")
        if depth.shape != rgb.shape[:2]:
            raise ValueError(f"depth must be (H,W) = {rgb.shape[:2]} like rgb, got {depth.shape}")
        size = (rgb.shape[1], rgb.shape[0])
        if self._size is not None and size != self._size:
            raise ValueError(f"frame size {_size_text(*size)} differs from the first frame's {_size_text(*self._size)}")
        self._size = size
        self._write(Path("rgb") / f"{stem}.png", encode_png(rgb))
        self._write(Path("depth") / f"{stem}.png", encode_png(depth_to_units(depth, self._meta.depth_scale)))
        self._stems.append(stem)
        self._stem_set.add(stem)

    def write_mask(self, kind: MaskKind, stem: str, mask: NDArray[np.generic]) -> None:
        """Writes masks/<kind>/<stem>.png (0/255) for a frame already written; frames without one are missed frames.

        Args:
            kind: ``"object"`` or ``"hand"``.
            mask: (H,W) bool (or 0/1), True = in the mask.
        """
        self._check_open()
        if kind not in MASK_KINDS:
            raise ValueError(f"mask kind must be one of {MASK_KINDS}, got {kind!r}")
        if stem not in self._stem_set:
            raise ValueError(f"no frame {stem!r} was written yet; write the frame before its masks")
        mask = bool_like("mask", np.asarray(mask))
        assert self._size is not None
        if mask.shape != self._size[::-1]:
            raise ValueError(f"mask must be (H,W) = {self._size[::-1]}, got {mask.shape}")
        self._write(Path("masks") / kind / f"{stem}.png", encode_png(mask))

    def write_hand_estimates(self, estimates: HandEstimates) -> None:
        """Writes hand/estimates.npz; its T must equal the number of frames at commit."""
        self._check_open()
        target = self._temp / HAND_ESTIMATES
        target.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(target, **estimates.arrays())
        self._hand_frames = estimates.num_frames

    def write_gt(self, name: str, array: NDArray[np.generic]) -> None:
        """Writes gt/<name>.npy; the contract's arrays (camera_poses, object_poses, hand_joints, hand_vertices,
        contacts) are checked now and their T against the number of frames at commit."""
        self._check_open()
        if not _GT_NAME.fullmatch(name):
            raise ValueError(f"gt name {name!r} must be an identifier (letters, digits, '_')")
        array = np.asarray(array)
        try:
            array = check_gt_array(name, array, array.shape[0] if array.ndim else 0)
        except ValueError as error:
            raise ValueError(f"gt/{name}.npy: {error}") from None
        target = self._temp / "gt" / f"{name}.npy"
        target.parent.mkdir(parents=True, exist_ok=True)
        np.save(target, array, allow_pickle=False)
        self._gt_frames[name] = array.shape[0] if array.ndim else 0

    def write_gt_mesh(self, mesh: trimesh.Trimesh) -> None:
        """Writes gt/object_mesh.obj, the object's mesh in the object frame, metres."""
        self._check_open()
        if len(mesh.faces) == 0 or not np.isfinite(mesh.vertices).all():
            raise ValueError("the object mesh must have faces and finite vertices")
        self._write(Path("gt") / OBJECT_MESH, mesh.export(file_type="obj", include_texture=False).encode("utf-8"))

    def commit(self) -> Path:
        """Writes meta.yaml and cam_K.txt, checks the frame counts, and renames the sequence into place.

        Returns:
            the sequence directory.

        Raises:
            ValueError: no frames, no intrinsics, or hand/gt arrays whose T differs from the number of frames
                (the writer is then aborted).
        """
        self._check_open()
        try:
            problem = self._problem()
            if problem:
                raise ValueError(f"{self.path}: {problem}")
            assert self._K is not None
            self._write(Path("meta.yaml"), yaml.safe_dump(self._meta.to_mapping(), sort_keys=False).encode())
            self._write(Path("cam_K.txt"), format_K(self._K).encode())
        except BaseException as error:
            self._finish(error)
            raise
        self._done = True
        self._cleanup.detach()
        self._directory.__exit__(None, None, None)  # the rename; on failure it removes the temp dir itself
        return self.path

    def abort(self) -> None:
        """Discards everything written; ``path`` is left as it was."""
        if not self._done:
            self._finish(_Aborted())

    def _problem(self) -> str | None:
        if not self._stems:
            return "no frames were written"
        if self._K is None:
            return "no intrinsics were written (call write_K)"
        T = len(self._stems)
        if self._hand_frames is not None and self._hand_frames != T:
            return f"hand estimates have {self._hand_frames} frames, the sequence {T}"
        for name, frames in self._gt_frames.items():
            if name in GT_ARRAYS and frames != T:
                return f"gt/{name}.npy has {frames} frames, the sequence {T}"
        return None

    def _finish(self, error: BaseException) -> None:
        self._done = True
        # Hands the error to atomic_directory, which deletes the temp dir; it re-raises nothing we need here.
        self._directory.__exit__(type(error), error, error.__traceback__)
        self._cleanup.detach()

    def _write(self, relative: Path, data: bytes) -> None:
        # Plain writes: the whole directory becomes visible at once on commit, so single files need no rename.
        target = self._temp / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
