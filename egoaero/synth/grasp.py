"""Grasp synthesis for the synthetic demos: place a right hand on an object and close each finger until it
touches the surface, with the thumb opposing the fingers.

Finger closure is a one-parameter curl per finger (MCP, PIP and DIP flex together, as human fingers couple them);
each finger stops at the first curl where any of its vertices comes within `contact_gap` of the object (or the
table). That is what makes the grasp contact real rather than scripted: contact optimization downstream is judged
against these true contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.geometry.surface import SurfaceSamples
from egoaero.hand.model import OpenHand
from egoaero.hand.skeleton import FINGER_BONES, FINGERS, NUM_BONES
from egoaero.synth.objects import GraspSpec

# Joint flexion at full curl (radians) per finger bone (proximal, middle, distal); the second closing phase
# flexes only the two distal joints, as fingers do when the proximal phalanx already rests on an edge.
_FULL_CURL = np.deg2rad([80.0, 100.0, 65.0])
_DISTAL_CURL = np.deg2rad([0.0, 60.0, 50.0])
# Thumb: extended at curl 0, flexing at CMC/MCP/IP toward the palm and the fingers (its pad faces them).
_THUMB_OPEN = np.array([0.0, -0.25, 0.0])
_THUMB_FULL_CURL = np.deg2rad([60.0, 45.0, 60.0])
# Where the grasp centre sits in the hand frame: side (power) grasps hold it in front of the MCP row under the
# palm; top grasps hold a low object under the middle phalanges, so curling fingers reach its far side before
# the table.
_GRASP_POINT_HAND = {"side": np.array([0.080, 0.004]), "top": np.array([0.125, 0.004])}


@dataclass(frozen=True)
class Grasp:
    """A static grasp in the object frame.

    hand_in_object: (4,4) hand-to-object transform.
    closed_rotvecs: (16,3) bone-local axis-angle of the closed grasp, radians.
    open_rotvecs: (16,3) pre-shape used during approach and after release.
    curls: (5,) final curl of thumb..little in [0,1].
    """

    hand_in_object: np.ndarray
    closed_rotvecs: np.ndarray
    open_rotvecs: np.ndarray
    curls: np.ndarray


def finger_rotvecs(
    curls: np.ndarray, distal: np.ndarray | None = None, spread: float = 0.0, thumb_base: np.ndarray | None = None
) -> np.ndarray:
    """Bone-local axis-angle (16,3) for per-finger curls (5,) thumb..little in [0,1].

    distal: (5,) optional extra flexion of the two distal joints in [0,1] (second closing phase).
    thumb_base: (3,) CMC axis-angle the thumb curl starts from (its opposition), radians.
    """
    distal = np.zeros(5) if distal is None else distal
    thumb_base = _THUMB_OPEN if thumb_base is None else thumb_base
    rv = np.zeros((NUM_BONES, 3))
    for f, finger in enumerate(FINGERS):
        bones = FINGER_BONES[finger]
        if finger == "thumb":
            rv[bones[0]] = thumb_base
            for k, b in enumerate(bones):
                rv[b, 1] += curls[f] * _THUMB_FULL_CURL[k] + distal[f] * _DISTAL_CURL[k]
        else:
            for k, b in enumerate(bones):
                rv[b, 1] = curls[f] * _FULL_CURL[k] + distal[f] * _DISTAL_CURL[k]
            rv[bones[0], 2] = spread * (1.5 - (f - 1))  # abduction fans the fingers
    return rv


def _hand_orientation(spec: GraspSpec, tilt: float) -> np.ndarray:
    """Hand-to-object rotation for a grasp kind; `tilt` (radians) rolls the hand about the approach axis."""
    a = np.asarray(spec.approach, dtype=np.float64)
    if spec.kind == "side":
        z = -a
        y = np.array([0.0, 0.0, 1.0])
    elif spec.kind == "top":
        z = np.array([0.0, 0.0, 1.0])
        y = np.array([-1.0, 0.0, 0.0])  # thumb along -x, fingers across the long x axis
    else:
        raise ValueError(f"unknown grasp kind '{spec.kind}' (expected side or top)")
    x = np.cross(y, z)
    r = np.stack([x, y, z], axis=1)
    c, s = np.cos(tilt), np.sin(tilt)
    roll = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])  # about the hand's z (the approach axis)
    return r @ roll


def _min_clearance(points_obj: np.ndarray, surface: SurfaceSamples) -> float:
    """Smallest signed distance of points to the object or the table plane (object frame, z = 0 is the table).

    Uses |x - pi(x)| signed by the side of the nearest sample's normal: the plane distance (x - pi)^T n alone
    underestimates clearance far from the surface, which would stop the palm march early.
    """
    dist, idx = surface.nearest(points_obj)
    side = np.einsum("ij,ij->i", points_obj - surface.points[idx], surface.normals[idx])
    sd = np.where(side < 0, -dist, dist)
    return float(min(sd.min(), points_obj[:, 2].min()))


def synthesize_grasp(
    hand: OpenHand,
    spec: GraspSpec,
    surface: SurfaceSamples,
    rng: np.random.Generator,
    contact_gap: float,
    palm_clearance: float,
) -> Grasp:
    """Place the hand for `spec` and close the fingers onto the object (object frame, metres)."""
    tilt = float(rng.uniform(-0.15, 0.15))
    rot = _hand_orientation(spec, tilt)
    centre = np.asarray(spec.centre, dtype=np.float64)
    open_rv = finger_rotvecs(np.array([0.15, 0.1, 0.1, 0.1, 0.1]), spread=0.05)
    # The march clears the palm (side grasps) or the whole open hand (top grasps: the fingers overhang the object).
    palm_idx = (np.flatnonzero((hand.vertex_bone == 0) | (hand.vertex_bone == FINGER_BONES["thumb"][0]))
                if spec.kind == "side" else np.arange(hand.num_vertices))

    def pose_at(depth: float) -> np.ndarray:
        # Grasp centre in the hand frame: in front of the MCP row and `depth` below the palm plane.
        t = np.eye(4)
        t[:3, :3] = rot
        point = _GRASP_POINT_HAND[spec.kind]
        t[:3, 3] = centre - rot @ np.array([point[0], point[1], -depth])
        return t

    # Bring the palm in from far away until it first comes within the clearance (a march from outside, not a
    # bisection: signed distances deep inside non-convex or multi-part meshes are not monotone).
    palm_rest = hand.forward(np.eye(4), open_rv).vertices[palm_idx]

    def palm_clear(depth: float) -> float:
        t = pose_at(depth)
        return _min_clearance(palm_rest @ t[:3, :3].T + t[:3, 3], surface)

    # Raise the grasp centre if the open hand would dip into the table (short objects held from the side).
    far = pose_at(0.30)
    sink = palm_clearance - float(hand.forward(far, open_rv).vertices[:, 2].min())
    if sink > 0:
        centre = centre + np.array([0.0, 0.0, sink + 0.002])
    depth = 0.30
    while depth > 0.0 and palm_clear(depth - 0.002) >= palm_clearance:
        depth -= 0.002
    hand_in_object = pose_at(depth)

    curls, distal = np.zeros(5), np.zeros(5)

    def clearance(f: int, c: float, d: float, idx: np.ndarray, base: np.ndarray = _THUMB_OPEN) -> float:
        cc, dd = np.zeros(5), np.zeros(5)
        cc[f], dd[f] = c, d
        v = hand.forward(hand_in_object, finger_rotvecs(cc, dd, thumb_base=base)).vertices[idx]
        return _min_clearance(v, surface)

    for f, finger in enumerate(FINGERS[1:], start=1):
        bones = FINGER_BONES[finger]
        idx_all = np.flatnonzero(np.isin(hand.vertex_bone, bones))
        idx_distal = np.flatnonzero(np.isin(hand.vertex_bone, bones[1:]))
        curls[f] = _close_until_contact(lambda c: clearance(f, c, 0.0, idx_all), contact_gap)
        if curls[f] < 1.0:
            distal[f] = _close_until_contact(lambda d: clearance(f, curls[f], d, idx_distal), contact_gap)

    # Thumb: try a few CMC oppositions, close each until contact, keep the one whose pad best opposes the fingers
    # (contact normals most anti-parallel) — "thumb opposing at least one finger".
    closed = hand.forward(hand_in_object, finger_rotvecs(curls, distal)).vertices
    finger_normals = []
    for finger in FINGERS[1:]:
        pad = closed[hand.regions.pad_vertices(finger)]
        sd = surface.signed_distance(pad)
        if sd.distance.min() < 3 * contact_gap + 0.002:
            finger_normals.append(sd.normal[np.argmin(sd.distance)])
    thumb_idx = np.flatnonzero(np.isin(hand.vertex_bone, FINGER_BONES["thumb"]))
    pulp = hand.regions.pad_vertices("thumb")
    best = (np.inf, _THUMB_OPEN, 0.0)
    for abd in (-0.6, -0.3, 0.0, 0.3):
        for twist in (0.0, 0.4):
            base = _THUMB_OPEN + np.array([twist, 0.0, abd])
            if clearance(0, 0.0, 0.0, thumb_idx, base) < contact_gap:
                continue
            c = _close_until_contact(lambda c: clearance(0, c, 0.0, thumb_idx, base), contact_gap)
            cc = curls.copy()
            cc[0] = c
            v = hand.forward(hand_in_object, finger_rotvecs(cc, distal, thumb_base=base)).vertices[pulp]
            sd = surface.signed_distance(v)
            k = int(np.argmin(sd.distance))
            opposition = min((float(sd.normal[k] @ n) for n in finger_normals), default=0.0)
            score = opposition + 20.0 * max(0.0, float(sd.distance[k]) - contact_gap)  # pad must touch
            if score < best[0]:
                best = (score, base, c)
    _, thumb_base, curls[0] = best
    return Grasp(
        hand_in_object=hand_in_object,
        closed_rotvecs=finger_rotvecs(curls, distal, thumb_base=thumb_base),
        open_rotvecs=finger_rotvecs(np.full(5, 0.1), thumb_base=thumb_base, spread=0.05),
        curls=curls,
    )


def _close_until_contact(clearance_at, contact_gap: float, steps: int = 40) -> float:
    """Largest closure in [0,1] before `clearance_at(closure)` drops under the gap (march then bisect)."""
    prev = 0.0
    if clearance_at(0.0) < contact_gap:
        return 0.0
    for k in range(1, steps + 1):
        c = k / steps
        if clearance_at(c) < contact_gap:
            lo, hi = prev, c
            for _ in range(10):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if clearance_at(mid) < contact_gap else (mid, hi)
            return lo
        prev = c
    return 1.0
