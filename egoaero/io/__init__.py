"""Sequence reading, writing and validation (format `egoaero-seq/1`), run layout and atomic writes.

This package is the only place in egoaero that touches files.
"""

from egoaero.io.atomic import (
    atomic_directory,
    atomic_save_npy,
    atomic_save_npz,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_png,
    atomic_write_text,
)
from egoaero.io.errors import SequenceError
from egoaero.io.frames import Frame, iter_frames
from egoaero.io.ground_truth import GroundTruth
from egoaero.io.hand_estimates import HandEstimates
from egoaero.io.meta import FORMAT, SequenceMeta
from egoaero.io.run_layout import RunLayout
from egoaero.io.sequence import MASK_KINDS, MaskKind, Sequence, SequenceWriter, depth_to_units
from egoaero.io.validate import validate_sequence

__all__ = [
    "FORMAT",
    "Frame",
    "MASK_KINDS",
    "GroundTruth",
    "HandEstimates",
    "MaskKind",
    "RunLayout",
    "Sequence",
    "SequenceError",
    "SequenceMeta",
    "SequenceWriter",
    "atomic_directory",
    "iter_frames",
    "atomic_save_npy",
    "atomic_save_npz",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_png",
    "atomic_write_text",
    "depth_to_units",
    "validate_sequence",
]
