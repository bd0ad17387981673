"""Offline gap filling explained by the palm: a pick-up or put-down inside a hidden stretch, and long carried gaps
(egoaero.object.gaps). The plain interpolation and the carried-through cases are in test_tracker.py."""

from __future__ import annotations

import numpy as np
from test_tracker import curved_motion, hand_riding_with, lost, observed, pose_errors

from egoaero.object.gaps import fill_gaps
from egoaero.object.result import TrackStatus


def put_down(n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(n,4,4) object truth carried along the arc until frame k, then resting there; and the (n,4,4) palm path,
    which holds the object until k and goes on along the arc after it (the hand leaving)."""
    arc = curved_motion(n)
    truth = np.stack([arc[min(t, k)] for t in range(n)])
    return truth, arc


def assert_exact(out, truth, frames) -> None:
    for t in frames:
        assert out[t].status == TrackStatus.INTERPOLATED
        rot, trans = pose_errors(out[t].pose, truth[t], truth[0], truth[0])
        assert rot < 1e-6 and trans < 1e-6, f"frame {t}: {rot} deg, {trans} mm"


def test_a_put_down_inside_the_gap_follows_the_palm_then_rests():
    truth, palm = put_down(9, 4)
    results = [observed(truth[0])] + [lost() for _ in range(7)] + [observed(truth[8])]
    out = fill_gaps(results, 30, hand=hand_riding_with(palm))
    assert_exact(out, truth, range(1, 8))
    plain = fill_gaps(results, 30)
    assert max(pose_errors(plain[t].pose, truth[t], truth[0], truth[0])[1] for t in range(1, 8)) > 10.0


def test_a_pick_up_inside_the_gap_rests_then_follows_the_palm():
    truth, palm = put_down(9, 4)
    truth, palm = truth[::-1].copy(), palm[::-1].copy()  # backwards in time: resting until 4, carried after
    results = [observed(truth[0])] + [lost() for _ in range(7)] + [observed(truth[8])]
    out = fill_gaps(results, 30, hand=hand_riding_with(palm))
    assert_exact(out, truth, range(1, 8))


def test_a_gap_longer_than_max_gap_is_filled_only_when_the_palm_explains_it():
    truth = curved_motion(12)
    results = [observed(truth[0])] + [lost() for _ in range(10)] + [observed(truth[11])]
    assert all(r.pose is None for r in fill_gaps(results, 5)[1:11])
    assert_exact(fill_gaps(results, 5, hand=hand_riding_with(truth)), truth, range(1, 11))
    # A palm that goes the other way explains nothing: the long gap stays without poses.
    assert all(r.pose is None for r in fill_gaps(results, 5, hand=hand_riding_with(truth[::-1]))[1:11])
