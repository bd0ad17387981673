"""A small contact scene: the open hand (rest pose, palm down) over a two-step block whose upper step lies under
the four fingertips and whose lower step lies under the thumb, so the thumb pulp and every fingertip pad hover
the same height above the object (object frame = table frame, the object at the origin)."""

from __future__ import annotations

import numpy as np
import trimesh

from egoaero.contact.regions import ContactRegions
from egoaero.geometry.surface import SurfaceSamples
from egoaero.hand.model import OpenHand
from egoaero.hand.skeleton import FINGER_PAD_REGION, FINGERS

_HAND = OpenHand()
_REST = _HAND.forward(np.eye(4), np.zeros((16, 3))).vertices


def _block() -> trimesh.Trimesh:
    label = _HAND.regions.label
    thumb = _REST[label == int(FINGER_PAD_REGION["thumb"])]
    pads = _REST[np.isin(label, [int(FINGER_PAD_REGION[f]) for f in FINGERS[1:]])]
    split = 0.5 * (pads[:, 1].max() + thumb[:, 1].min())
    x0, x1 = min(pads[:, 0].min(), thumb[:, 0].min()) - 0.03, max(pads[:, 0].max(), thumb[:, 0].max()) + 0.03
    parts = []
    for top, y0, y1 in ((pads[:, 2].min(), pads[:, 1].min() - 0.03, split),
                        (thumb[:, 2].min(), split, thumb[:, 1].max() + 0.03)):
        box = trimesh.creation.box(extents=(x1 - x0, y1 - y0, 0.05))
        box.apply_translation([(x0 + x1) / 2, (y0 + y1) / 2, top - 0.025])
        parts.append(box)
    return trimesh.util.concatenate(parts)


BLOCK = _block()


def regions() -> ContactRegions:
    r = _HAND.regions
    return ContactRegions.from_labels(r.label, r.finger, r.chain_weight)


def surface(count: int = 20000) -> SurfaceSamples:
    return SurfaceSamples.from_mesh(BLOCK, count, np.random.default_rng(0))


def hovering_hand(T: int, height: float, drift: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (T,V,3) float32 and joints (T,21,3), table frame: the rest hand with its pads' lowest vertices
    `height` metres above the block (< 0: inside), drifting `drift` metres along x per frame."""
    pose = np.tile(np.eye(4), (T, 1, 1))
    pose[:, 2, 3] = height
    pose[:, 0, 3] = drift * np.arange(T)
    state = _HAND.forward(pose, np.zeros((T, 16, 3)))
    return state.vertices.astype(np.float32), state.joints


def object_poses(T: int) -> np.ndarray:
    return np.tile(np.eye(4), (T, 1, 1))
