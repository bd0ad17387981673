"""Offline gap filling: poses for the frames between two observed frames that the tracker could not observe.

A hidden object either rests (still in the world: it moves in the image only with the head) or rides in the hand
(it moves rigidly with the palm). A hidden stretch is explained by one of these motions, or by a pick-up or a
put-down inside it (rest, then carried from frame k; carried, then resting from frame k). Each explanation carries
the pose at one end of the gap to the other end; the one that lands nearest the observed pose there is used if it
lands within the tolerance (resting through the gap is no candidate where the object was seen moving with the palm
on both sides of it), else plain interpolation (in the world frame: a resting object) up to `max_gap`
frames. Every filled frame has status INTERPOLATED: nothing downstream mistakes it for an observation.

The palm's motion comes from the hand track (stage hand's depth-corrected joints). The estimator behind it often
misses the hand right where the object reappears from behind an occluder; an end without a hand estimate is
replaced by the nearest observed frame with one (at most `anchor_search` observed frames away).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.geometry import se3
from egoaero.object.hand_prior import HandMotionPrior
from egoaero.object.motion import HeadMotion, pose_jump
from egoaero.object.result import FrameResult, TrackStatus

REST, CARRIED = "rest", "carried"


@dataclass(frozen=True)
class GapConfig:
    """conf/tracker/default.yaml `gaps`."""

    carried_deg: float = 15.0   # an explanation's end pose within this rotation ...
    carried_mm: float = 30.0    # ... and origin distance of the observed one
    anchor_search: int = 3      # observed frames searched past a gap's end for one with a hand estimate


@dataclass(frozen=True)
class _Segment:
    kind: str   # REST or CARRIED
    start: int  # frame
    end: int    # frame > start


class _Explanation:
    """A hidden stretch's motion as consecutive segments, each resting or carried, from frame `segments[0].start`
    to `segments[-1].end`."""

    def __init__(self, segments: list[_Segment], hand: HandMotionPrior | None, head: HeadMotion) -> None:
        self.segments, self.hand, self.head = segments, hand, head

    @property
    def start(self) -> int:
        return self.segments[0].start

    @property
    def end(self) -> int:
        return self.segments[-1].end

    def move(self, pose: np.ndarray, src: int, dst: int) -> np.ndarray | None:
        """The (4,4) object-to-camera `pose` at frame `src` carried to frame `dst` by the segments between them;
        None where a carried part needs a hand estimate the track does not have."""
        forward = dst >= src
        lo, hi = (src, dst) if forward else (dst, src)
        for seg in (self.segments if forward else reversed(self.segments)):
            a, b = max(lo, seg.start), min(hi, seg.end)
            if a >= b:
                continue
            u, v = (a, b) if forward else (b, a)
            if seg.kind == REST:
                pose = self.head.moved(pose, u, v)
            else:
                assert self.hand is not None, "a carried segment needs the hand's motion"
                moved = self.hand.propagate(pose, u, v)
                if moved is None:
                    return None
                pose = moved
        return pose


def fill_gaps(results: list[FrameResult], max_gap: int, hand: HandMotionPrior | None = None,
              camera_poses: np.ndarray | None = None, cfg: GapConfig = GapConfig()) -> list[FrameResult]:
    """Poses for the frames between observed frames (see the module docstring); the input is not modified.

    Args:
        results: per-frame tracker results; observed ones (status.observed) have poses.
        max_gap: the longest gap, frames, that plain interpolation fills (one the palm explains may be longer).
        hand: the hand estimator's palm motion, or None.
        camera_poses: (T,4,4) camera-to-world poses of stage ego_motion, metres, or None (a still head).

    Frames before the first or after the last observed frame stay without a pose.
    """
    out = list(results)
    head = HeadMotion(camera_poses)
    observed = [t for t, r in enumerate(results) if r.status.observed]
    for i, (a, b) in enumerate(zip(observed[:-1], observed[1:])):
        if b - a < 2:
            continue
        ex = None
        if hand is not None:
            before = [f for f in reversed(observed[max(i - cfg.anchor_search, 0):i + 1]) if hand.has(f)]
            after = [f for f in observed[i + 1:i + 2 + cfg.anchor_search] if hand.has(f)]
            if before and after:
                # Seen moving with the palm on both sides of the gap: a hand that let go, went away and came
                # back to the same grasp is far less likely than the carry (a pour lifts the object and puts it
                # back where it was, so resting through the gap may land as near as carrying it).
                window = hand.cfg.window
                through = (bool(hand.carried(_track(results, observed[max(i - window + 1, 0):i + 1]), head))
                           and bool(hand.carried(_track(results, observed[i + 1:i + 1 + window]), head)))
                ex = _best_explanation(results, hand, head, before[0], a, b, after[0], cfg, through)
        if ex is None and b - a <= max_gap + 1:
            # Plain interpolation in the world frame is following the resting explanation.
            ex = _Explanation([_Segment(REST, a, b)], hand, head)
        for t, pose in ({} if ex is None else _follow(results, ex, a, b)).items():
            r = results[t]
            out[t] = FrameResult(pose, TrackStatus.INTERPOLATED, r.residual_mm, r.inlier_ratio, 0.0, r.matches,
                                 r.reason)
    return out


def _track(results: list[FrameResult], frames: list[int]) -> list[tuple[int, np.ndarray]]:
    """(frame, pose) of observed frames, as HandMotionPrior.carried takes them."""
    return [(f, pose) for f in frames if (pose := results[f].pose) is not None]


def _explanations(hand: HandMotionPrior, head: HeadMotion, a_hand: int, a: int, b: int, b_hand: int
                  ) -> list[_Explanation]:
    """Carried through the gap (between the frames with a hand, a_hand <= a and b_hand >= b), and every pick-up
    and put-down inside it. Resting through the gap is plain interpolation, not listed."""
    out = [_Explanation([_Segment(CARRIED, a_hand, b_hand)], hand, head)]
    for k in range(a + 1, b):
        out.append(_Explanation([_Segment(REST, a, k), _Segment(CARRIED, k, b_hand)], hand, head))
        out.append(_Explanation([_Segment(CARRIED, a_hand, k), _Segment(REST, k, b)], hand, head))
    return out


def _best_explanation(results: list[FrameResult], hand: HandMotionPrior, head: HeadMotion, a_hand: int, a: int,
                      b: int, b_hand: int, cfg: GapConfig, carried_through: bool = False) -> _Explanation | None:
    """The explanation whose end lands nearest the observed pose there, or None when none lands within the
    tolerance or resting through the gap lands nearer (that is the plain interpolation; not a candidate when
    `carried_through`: the object was seen moving with the palm on both sides)."""
    def miss(ex: _Explanation) -> float:
        """How far the explanation lands from the observed end pose, deg + mm as the tracker's prior distance (inf:
        not within the tolerance). Rotation counts: a put-down 2 frames into a pour lands 4 mm nearer than the
        carry that really happened, but 4 degrees further."""
        T0, T1 = results[ex.start].pose, results[ex.end].pose
        assert T0 is not None and T1 is not None
        landed = ex.move(T0, ex.start, ex.end)
        if landed is None:
            return np.inf
        deg, mm = pose_jump(landed, T1)
        return deg + mm if deg <= cfg.carried_deg and mm <= cfg.carried_mm else np.inf

    misses = [(miss(ex), n, ex) for n, ex in enumerate(_explanations(hand, head, a_hand, a, b, b_hand))]
    best, _, ex = min(misses, key=lambda m: m[:2])
    if not np.isfinite(best) or (not carried_through and miss(_Explanation([_Segment(REST, a, b)], hand, head)) < best):
        return None
    return ex


def _follow(results: list[FrameResult], ex: _Explanation, a: int, b: int) -> dict[int, np.ndarray]:
    """The (4,4) poses of the gap frames strictly between the observed frames a and b under the explanation."""
    T0, T1, Ta, Tb = (results[f].pose for f in (ex.start, ex.end, a, b))
    assert T0 is not None and T1 is not None and Ta is not None and Tb is not None
    known = {a: Ta, b: Tb}
    for t in range(a + 1, b):
        fwd, bwd = ex.move(T0, ex.start, t), ex.move(T1, ex.end, t)
        if fwd is not None and bwd is not None:
            # The two paths differ by the explanation's miss at the far end: blend them, spreading it evenly.
            known[t] = se3.interpolate(fwd, bwd, (t - ex.start) / (ex.end - ex.start))
    frames = sorted(known)
    poses = {}
    for lo, hi in zip(frames[:-1], frames[1:]):
        for t in range(lo + 1, hi):  # no hand at t: between the neighbours the explanation placed
            poses[t] = se3.interpolate(known[lo], known[hi], (t - lo) / (hi - lo))
        if hi != b:
            poses[hi] = known[hi]
    return poses
