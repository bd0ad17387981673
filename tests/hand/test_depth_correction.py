import numpy as np
import pytest
import trimesh

from egoaero.hand.config import DepthCorrectionConfig, SmoothingConfig
from egoaero.hand.depth_correction import correct_frame, smooth_corrections, vertex_normals, visible_vertices
from egoaero.hand.model import OpenHand

from _scene import H, K, W, articulation, hand_pose, render


@pytest.fixture(scope="module")
def scene():
    hand = OpenHand()
    state = hand.forward(hand_pose(), articulation())
    depth, hand_mask, _ = render(hand, state.vertices)
    ray = state.joints[0] / np.linalg.norm(state.joints[0])
    bias = 0.035 * ray + np.array([0.001, -0.0005, 0.0])  # 3.5 cm along the viewing ray, 1 mm across
    return hand, state, depth, hand_mask, bias


def _recovered(delta, bias, ray_mm=4.0, total_mm=8.0):
    """Along the viewing ray (where the estimator's bias lies) within ray_mm; in 3D within total_mm (the open
    hand's overlapping parts leave a few mm across the ray in this scene: vertices of one part inside another
    are not on the surface the depth sees)."""
    err = delta + bias
    ray = np.array([0.0, 0.0, 1.0])
    return abs(err @ ray) * 1e3 < ray_mm and np.linalg.norm(err) * 1e3 < total_mm


def test_normals_face_outward_and_front_surface_is_the_back_of_the_hand(scene):
    hand, state, depth, _, _ = scene
    n = vertex_normals(state.vertices, hand.faces)
    reference = trimesh.Trimesh(state.vertices, hand.faces, process=False).vertex_normals
    assert (np.einsum("ij,ij->i", n, reference) > 0.9).mean() > 0.95
    visible, _ = visible_vertices(state.vertices, n, K, (H, W), DepthCorrectionConfig())
    assert 0.15 < visible.mean() < 0.6  # about the half that faces the camera, minus self-occlusion


def test_recovers_a_depth_bias_with_the_hand_mask(scene):
    hand, state, depth, hand_mask, bias = scene
    c = correct_frame(state.vertices + bias, hand.faces, depth, K, hand_mask, None, DepthCorrectionConfig())
    assert _recovered(c.delta, bias) and c.inliers >= 40


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_recovers_a_depth_bias_without_masks(scene, sign):
    hand, state, depth, _, bias = scene
    c = correct_frame(state.vertices + sign * bias, hand.faces, depth, K, None, None, DepthCorrectionConfig())
    assert _recovered(c.delta, sign * bias)


@pytest.mark.parametrize("with_object_mask", [True, False])
def test_an_occluder_in_front_of_the_hand_is_not_the_hand(with_object_mask):
    hand = OpenHand()
    state = hand.forward(hand_pose(), articulation())
    # a box 6 cm in front of the hand covering about a third of it
    depth, hand_mask, obj = render(hand, state.vertices, box=(0, H, W // 2 - 10, W // 2 + 25, 0.36))
    bias = np.array([0.0, 0.0, -0.03])
    c = correct_frame(state.vertices + bias, hand.faces, depth, K, hand_mask if with_object_mask else None,
                      obj if with_object_mask else None, DepthCorrectionConfig())
    assert _recovered(c.delta, bias)


def test_no_depth_means_no_trusted_correction(scene):
    hand, state, depth, hand_mask, bias = scene
    c = correct_frame(state.vertices + bias, hand.faces, np.zeros_like(depth), K, hand_mask, None,
                      DepthCorrectionConfig())
    assert np.isnan(c.delta).all() and c.inliers == 0


def test_smoothing_rejects_outliers_and_fills_untrusted_frames():
    T = 12
    raw = np.tile([0.0, 0.0, 0.03], (T, 1))
    raw[4] = [0.0, 0.0, 0.09]  # an outlying frame
    raw[7:9] = np.nan  # no trusted value
    valid = np.ones(T, bool)
    valid[11] = False
    out = smooth_corrections(raw, valid, SmoothingConfig(window=5, outlier=0.01))
    np.testing.assert_allclose(out[:11], np.tile([0.0, 0.0, 0.03], (11, 1)), atol=1e-12)
    assert np.isnan(out[11]).all()
    per_frame = smooth_corrections(raw, valid, SmoothingConfig(window=1, outlier=0.01))
    assert per_frame[4, 2] == pytest.approx(0.09) and per_frame[7, 2] == pytest.approx(0.03)


def test_smoothing_without_any_trusted_value_is_zero():
    out = smooth_corrections(np.full((4, 3), np.nan), np.ones(4, bool), SmoothingConfig(window=3, outlier=0.01))
    np.testing.assert_array_equal(out, 0.0)
