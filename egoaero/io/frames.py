"""Reading a sequence's frames ahead of the consumer.

PNG decoding releases the GIL inside OpenCV, so a reader thread overlaps it with the tracker's work on the
second core; the look-ahead is a few frames, so memory does not grow with the sequence length.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from egoaero.io.sequence import Sequence


@dataclass(frozen=True)
class Frame:
    """Frame `index`: rgb (H,W,3) uint8; depth (H,W) float32 metres (0 = invalid); object/hand masks (H,W) bool or
    None when the sequence has no mask folder of that kind."""

    index: int
    rgb: np.ndarray
    depth: np.ndarray
    object_mask: np.ndarray | None
    hand_mask: np.ndarray | None


def _read(seq: Sequence, i: int) -> Frame:
    return Frame(i, seq.rgb(i), seq.depth(i), seq.object_mask(i), seq.hand_mask(i))


def iter_frames(seq: Sequence, start: int = 0, stop: int | None = None, lookahead: int = 3) -> Iterator[Frame]:
    """Frames start..stop-1 in order, decoded `lookahead` frames ahead in a background thread."""
    stop = seq.num_frames if stop is None else min(stop, seq.num_frames)
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending: list[Future[Frame]] = []
        nxt = start
        while nxt < stop and len(pending) < lookahead:
            pending.append(pool.submit(_read, seq, nxt))
            nxt += 1
        while pending:
            frame = pending.pop(0).result()
            if nxt < stop:
                pending.append(pool.submit(_read, seq, nxt))
                nxt += 1
            yield frame
