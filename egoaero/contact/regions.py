"""The three contact regions of an active frame (thumb pulp, the dynamically selected opposing fingertip, the
thenar region) from the hand model's region labels, and the finger-chain weights of the joints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.contact.gaps import pad_vertex_sets, thenar_vertices
from egoaero.hand.skeleton import FINGER_KEYPOINTS, FINGERS, NUM_KEYPOINTS

THUMB = 0
OPPOSING_CANDIDATES = (1, 2, 3, 4)  # index, middle, ring, little


@dataclass(frozen=True)
class ContactRegions:
    """Vertex index sets of a hand mesh's contact regions.

    Attributes:
        pads: 5 index arrays, the fingertip pads thumb..little (the thumb's is the pulp C^thumb).
        thenar: index array of the thenar ("hukou") region C^hukou.
        finger: (V,) int finger of each vertex (0..4 thumb..little, -1 palm).
        chain_weight: (V,) float alpha_i^f in [0,1] (0 at a finger's base and on the palm, 1 at its tip).
    """

    pads: tuple[np.ndarray, ...]
    thenar: np.ndarray
    finger: np.ndarray
    chain_weight: np.ndarray

    @classmethod
    def from_labels(cls, label: np.ndarray, finger: np.ndarray, chain_weight: np.ndarray) -> ContactRegions:
        """From the demo's hand_label (V,) Region, hand_finger (V,) and hand_chain_weight (V,)."""
        chain = np.where(np.asarray(finger) >= 0, np.clip(np.asarray(chain_weight, float), 0.0, 1.0), 0.0)
        return cls(pads=tuple(pad_vertex_sets(label)), thenar=thenar_vertices(label),
                   finger=np.asarray(finger, np.int64), chain_weight=chain)

    def usable(self) -> str | None:
        """None when the labels carry the thumb pulp and at least one opposing pad; else why not."""
        if len(self.pads[THUMB]) == 0:
            return "the hand model has no thumb pulp vertices"
        if not any(len(self.pads[f]) for f in OPPOSING_CANDIDATES):
            return "the hand model has no non-thumb fingertip pad vertices"
        return None


def select_opposing(pad_distance: np.ndarray) -> np.ndarray:
    """The paper's f_t^opp = argmin over index..little of D_f(t), per frame.

    Args:
        pad_distance: (T,5) distance statistic D_f(t) of each fingertip pad (thumb..little), metres; NaN where a
            pad has no vertices or the frame no pose.

    Returns:
        (T,) int in 1..4 (index..little); 1 where no candidate has a distance.
    """
    d = np.asarray(pad_distance, float)[:, 1:]
    d = np.where(np.isfinite(d), d, np.inf)
    return (np.argmin(d, axis=1) + 1).astype(np.int64)


def joint_fingers() -> np.ndarray:
    """(21,) int finger of each MANO-order keypoint (0..4 thumb..little; -1 the wrist)."""
    out = np.full(NUM_KEYPOINTS, -1, np.int64)
    for f, name in enumerate(FINGERS):
        out[list(FINGER_KEYPOINTS[name])] = f
    return out


def joint_chain_weights(joints: np.ndarray) -> np.ndarray:
    """Finger-chain weights of the keypoints, as the vertices' alpha: arc length along each finger's chain from its
    base (MCP; thumb CMC) = 0 to its tip = 1; the wrist 0.

    Args:
        joints: (T,21,3) keypoints, any frame, metres (NaN rows allowed).

    Returns:
        (T,21) float in [0,1] (0 where a frame has no joints).
    """
    joints = np.asarray(joints, float)
    out = np.zeros(joints.shape[:2])
    for name in FINGERS:
        kps = list(FINGER_KEYPOINTS[name])
        bones = np.linalg.norm(np.diff(joints[:, kps], axis=1), axis=-1)  # (T,3)
        arc = np.concatenate([np.zeros((len(joints), 1)), np.cumsum(bones, axis=1)], axis=1)
        total = arc[:, -1:]
        w = np.divide(arc, total, out=np.zeros_like(arc), where=np.isfinite(total) & (total > 0))
        out[:, kps] = np.nan_to_num(w)
    return out
