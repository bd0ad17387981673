import numpy as np
import pytest

from egoaero.geometry import so3
from egoaero.hand.config import FitConfig
from egoaero.hand.fit import estimate_scale, fit_open_hand
from egoaero.hand.interpolate import interpolate_gaps
from egoaero.timeline import gaps
from egoaero.hand.model import HandShape, OpenHand
from egoaero.hand.skinned_regions import regions_from_skinning

from _scene import articulation, hand_pose


def _track(hand, T=10):
    poses = np.stack([hand_pose(x=0.004 * t, yaw=0.05 * t) for t in range(T)])
    rv = np.stack([articulation(0.1 + 0.03 * t) for t in range(T)])
    return hand.forward(poses, rv)


def test_fit_recovers_joints_mesh_and_scale():
    truth = OpenHand(HandShape(scale=0.95))
    state = _track(truth, 6)
    valid = np.array([True, True, False, True, True, True])
    assert estimate_scale(state.joints, valid) == pytest.approx(0.95, abs=0.005)
    fit = fit_open_hand(state.joints, valid, FitConfig())
    assert np.isnan(fit.vertices[2]).all()
    assert np.nanmax(fit.residual_mm) < 2.0
    err = np.linalg.norm(fit.vertices[valid] - state.vertices[valid], axis=-1)
    assert np.median(err) < 3e-3


def test_fit_of_a_left_hand_is_the_mirror_image():
    hand = OpenHand()
    state = _track(hand, 2)
    mirror = np.array([-1.0, 1.0, 1.0])
    fit = fit_open_hand(state.joints * mirror, np.ones(2, bool), FitConfig(), is_rhand=False)
    assert fit.mirrored and np.median(np.linalg.norm(fit.vertices - state.vertices * mirror, axis=-1)) < 3e-3
    np.testing.assert_array_equal(fit.faces, hand.faces[:, ::-1])


def test_short_gaps_are_interpolated_and_flagged_long_ones_stay_invalid():
    hand = OpenHand()
    state = _track(hand, 10)
    valid = np.ones(10, bool)
    valid[2:4] = False  # 2 frames
    valid[5:9] = False  # 4 frames
    assert gaps(valid) == [(1, 4), (4, 9)]
    out = interpolate_gaps(state.vertices, state.joints, valid, max_gap=3)
    np.testing.assert_array_equal(out.interpolated, np.isin(np.arange(10), [2, 3]))
    np.testing.assert_array_equal(out.valid, ~np.isin(np.arange(10), [5, 6, 7, 8]))
    assert np.isnan(out.joints[5:9]).all() and np.isfinite(out.vertices[2:4]).all()
    # the motion is smooth, so the interpolated frames are close to the truth; the hand keeps its size
    assert np.abs(out.joints[2:4] - state.joints[2:4]).max() < 4e-3
    size = np.linalg.norm(out.joints[:, 12] - out.joints[:, 0], axis=-1)
    assert abs(size[2] - size[1]) < 2e-3


def test_no_gaps_at_the_ends():
    valid = np.array([False, True, True, False])
    out = interpolate_gaps(np.zeros((4, 5, 3)), np.zeros((4, 21, 3)), valid, max_gap=5)
    assert not out.interpolated.any() and np.isnan(out.joints[[0, 3]]).all()


def test_regions_from_skinning_agree_with_the_open_hand_in_any_pose_frame():
    hand = OpenHand()
    R, t = so3.exp(np.array([0.3, -1.0, 2.0])), np.array([0.1, 0.2, 0.5])
    r = regions_from_skinning(hand.rest_vertices @ R.T + t, hand.faces, hand.vertex_bone, hand.rest_joints() @ R.T + t)
    assert (r.label == hand.regions.label).mean() > 0.99
    np.testing.assert_array_equal(r.finger, hand.regions.finger)
    np.testing.assert_allclose(r.chain_weight, hand.regions.chain_weight, atol=1e-9)
