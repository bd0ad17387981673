"""PNG/JPEG encoding and decoding shared by the sequence reader, writer and atomic writes.

Arrays are in NumPy's channel order for callers (RGB, RGBA); OpenCV's BGR order never leaves this module.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from egoaero.io.errors import SequenceError

# Level 1 with the SUB filter encodes a 640x480 frame about 3x faster than OpenCV's default (level 3, adaptive
# filters) for files ~7% larger (measured on rendered RGB and 16-bit depth); decode speed is the same.
PNG_COMPRESSION = 1
_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION]
if hasattr(cv2, "IMWRITE_PNG_FILTER"):  # OpenCV >= 4.10
    _PNG_PARAMS += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB]

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"IEND\xaeB`\x82"  # the IEND chunk type and its CRC: the last 8 bytes of every complete PNG
_JPEG_START = b"\xff\xd8"
_JPEG_END = b"\xff\xd9"


def encode_png(image: NDArray[np.generic]) -> bytes:
    """Encodes an image as PNG bytes.

    Args:
        image: (H,W) grey, (H,W,3) RGB or (H,W,4) RGBA; uint8 or uint16. A bool (H,W) mask is written as 0/255.
    """
    array = np.asarray(image)
    if array.dtype == np.bool_:
        array = array.astype(np.uint8) * np.uint8(255)
    if array.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"PNG images must be uint8 or uint16, got {array.dtype}")
    if array.ndim == 3 and array.shape[2] == 3:
        array = cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    elif array.ndim == 3 and array.shape[2] == 4:
        array = cv2.cvtColor(array, cv2.COLOR_RGBA2BGRA)
    elif array.ndim != 2:
        raise ValueError(f"PNG images must be (H,W), (H,W,3) or (H,W,4), got shape {array.shape}")
    ok, buffer = cv2.imencode(".png", np.ascontiguousarray(array), _PNG_PARAMS)
    if not ok:
        raise ValueError(f"OpenCV could not encode an image of shape {array.shape} as PNG")
    return buffer.tobytes()


def read_image(path: Path) -> NDArray[np.generic]:
    """Decodes an image file exactly as stored (no colour conversion, no EXIF rotation, bit depth kept).

    Returns:
        (H,W) or (H,W,C) array in OpenCV channel order (BGR / BGRA), uint8 or uint16.

    Raises:
        SequenceError: the file is missing, truncated or cannot be decoded.
    """
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise SequenceError(path, "missing") from None
    except OSError as error:
        raise SequenceError(path, f"unreadable ({error.strerror or error})") from None
    if not data:
        raise SequenceError(path, "empty file")
    _check_complete(path, data)
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise SequenceError(path, "cannot be decoded as an image (corrupt, or not a PNG/JPEG)")
    return image


def _check_complete(path: Path, data: bytes) -> None:
    # Some decoders (libjpeg in many OpenCV builds) return a grey-filled image for a cut-off file instead of
    # failing, so a missing end marker is checked before decoding. It also keeps libpng's stderr quiet.
    if data.startswith(_PNG_SIGNATURE) and not data.endswith(_PNG_END):
        raise SequenceError(path, "truncated PNG (no IEND chunk at the end of the file)")
    if data.startswith(_JPEG_START) and not data[-64:].rstrip(b"\x00").endswith(_JPEG_END):
        raise SequenceError(path, "truncated JPEG (no end-of-image marker at the end of the file)")


def bgr_to_rgb(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """(H,W), (H,W,3) BGR or (H,W,4) BGRA uint8 -> (H,W,3) RGB uint8 (grey is replicated, alpha dropped)."""
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def mask_to_bool(image: NDArray[np.generic]) -> NDArray[np.bool_]:
    """A decoded mask image -> (H,W) bool; non-zero is in the mask.

    Colour masks (FoundationPose's tools save some that way) count a pixel as in the mask when any colour channel
    is non-zero; an alpha channel is ignored.
    """
    if image.ndim == 2:
        return image != 0
    return (image[..., :3] != 0).any(axis=2)
