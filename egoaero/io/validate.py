"""`egoaero validate`: checks a whole sequence folder and reports the first problem in one line.

Cheap checks (meta.yaml, cam_K.txt, listings, hand estimates, gt/) run first so a broken file is reported in
milliseconds; then every image is decoded, because only a full decode catches a truncated or corrupt file.
Nothing is ever written.
"""

from __future__ import annotations

import os
import re
from decimal import Decimal
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import trimesh
from numpy.typing import NDArray

from egoaero.io._images import read_image
from egoaero.io.errors import SequenceError
from egoaero.io.ground_truth import GroundTruth
from egoaero.io.sequence import MASK_KINDS, Sequence

__all__ = ["validate_sequence"]


def validate_sequence(path: str | Path, check_frames: bool = True, workers: int | None = None) -> Sequence:
    """Checks a sequence folder against the `egoaero-seq/1` contract.

    Args:
        path: the sequence directory.
        check_frames: decode every colour, depth and mask image (the slow part: ~1-2 s for 300 VGA frames).
        workers: threads for decoding; default: the CPU count, at most 8.

    Returns:
        the opened sequence.

    Raises:
        SequenceError: the first problem found; ``str()`` names the file and says what is wrong.
    """
    sequence = Sequence.open(path)
    _check_listing(sequence)
    sequence.hand_estimates()
    if sequence.gt is not None:
        _check_gt(sequence.gt)
    if check_frames:
        sequence.image_size  # noqa: B018 - decodes frame 0 once, before the threads share it
        _check_all_frames(sequence, workers or min(8, os.cpu_count() or 1))
    return sequence


def _natural_key(stem: str) -> list[Decimal | str]:
    # Decimal, not int: timestamps such as "1650000000.45" and "1650000000.123" are fractions, already in order.
    parts = re.split(r"(\d+(?:\.\d+)?)", stem)
    return [Decimal(part) if index % 2 else part for index, part in enumerate(parts)]


def _check_listing(sequence: Sequence) -> None:
    root, stems = sequence.path, set(sequence.stems)
    for depth_file in sorted((root / "depth").glob("*.png")):
        if depth_file.stem not in stems and not depth_file.name.startswith("."):
            raise SequenceError(depth_file, f"no colour frame rgb/{depth_file.stem}.png or .jpg for this depth")
    # Readers sort stems as text; un-padded numbers ("9", "10") would then play out of time order.
    natural = sorted(sequence.stems, key=_natural_key)
    for text_order, number_order in zip(sequence.stems, natural):
        if text_order != number_order:
            raise SequenceError(
                root / "rgb",
                f"frame names sort differently as text and as numbers ({text_order!r} sorts before "
                f"{number_order!r}); zero-pad the numbers so they sort in time order",
            )
    masks = root / "masks"
    for kind in MASK_KINDS:
        directory = sequence.mask_dir(kind)
        if directory is None:
            continue
        for mask_file in sorted(directory.glob("*.png")):
            if mask_file.stem not in stems and not mask_file.name.startswith("."):
                raise SequenceError(mask_file, f"no colour frame {mask_file.stem!r} for this mask (check the names)")
        if directory != masks:
            stray = sorted(path for path in masks.glob("*.png") if not path.name.startswith("."))
            if stray:
                raise SequenceError(
                    stray[0], "a mask directly in masks/ beside masks/object/ or masks/hand/; use one convention"
                )


def _check_gt(gt: GroundTruth) -> None:
    for name in gt.names:
        gt.load(name)
    mesh_path = gt.object_mesh
    if mesh_path is None:
        return
    try:
        mesh = trimesh.load(mesh_path, force="mesh", process=False)
    except Exception as error:  # trimesh raises many types for malformed files
        raise SequenceError(mesh_path, f"unreadable mesh ({type(error).__name__}: {error})") from None
    if len(mesh.faces) == 0:
        raise SequenceError(mesh_path, "mesh has no faces")
    if not np.isfinite(mesh.vertices).all():
        raise SequenceError(mesh_path, "mesh has NaN/inf vertices")


def _check_binary(path: Path, image: NDArray[np.generic]) -> None:
    grey = image[..., :3].max(axis=2) if image.ndim == 3 else image
    if grey.dtype == np.uint8:
        values = np.flatnonzero(np.bincount(grey.ravel(), minlength=256))
    else:
        values = np.unique(grey)
    if values.size > 2:
        shown = ", ".join(str(v) for v in values[:4]) + (", ..." if values.size > 4 else "")
        raise SequenceError(
            path,
            f"not a binary mask: {values.size} distinct values ({shown}); expected 0 and one foreground value "
            "(a soft or multi-label mask must be thresholded or split)",
        )


def _check_frame(sequence: Sequence, i: int) -> None:
    sequence.rgb(i)
    sequence.depth(i)
    width, height = sequence.image_size
    for kind in MASK_KINDS:
        path = sequence.mask_path(kind, i)
        if path is None or not path.exists():  # no mask folder, or a missed frame
            continue
        image = read_image(path)
        if image.shape[:2] != (height, width):
            seen = f"{image.shape[1]}x{image.shape[0]}"
            raise SequenceError(path, f"size {seen} (WxH) differs from the colour size {width}x{height} (WxH)")
        _check_binary(path, image)


def _check_all_frames(sequence: Sequence, workers: int) -> None:
    # cv2 decodes without the GIL, so threads scale; results are read in frame order so the error reported is
    # always the earliest broken frame, whatever thread finished first.
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_check_frame, sequence, i) for i in range(sequence.num_frames)]
        try:
            for future in futures:
                future.result()
        except BaseException:
            pool.shutdown(cancel_futures=True)
            raise
