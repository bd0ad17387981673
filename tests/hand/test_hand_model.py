import numpy as np
import pytest

from egoaero.geometry import se3, so3
from egoaero.hand.model import OpenHand
from egoaero.hand.skeleton import FINGERTIP_KEYPOINTS, FINGER_BONES, FINGERS, Region


@pytest.fixture(scope="module")
def hand() -> OpenHand:
    return OpenHand()


def test_mesh_size_and_regions(hand):
    assert 1000 <= hand.num_vertices <= 3000
    for region in Region:
        assert len(hand.regions.vertices_of(region)) > 0, region
    for finger in FINGERS:
        pad = hand.regions.pad_vertices(finger)
        assert len(pad) >= 10
        assert np.all(hand.regions.finger[pad] == FINGERS.index(finger))


def test_zero_pose_is_rest_and_keypoints_in_mano_order(hand):
    state = hand.forward(np.eye(4), np.zeros((16, 3)))
    np.testing.assert_allclose(state.vertices, hand.rest_vertices, atol=1e-12)
    j = state.joints
    assert j.shape == (21, 3)
    np.testing.assert_allclose(j[0], 0.0)
    # middle tip is the farthest point along x; thumb is on +y, little on -y
    assert np.argmax(j[:, 0]) == 12
    assert j[4, 1] > j[8, 1] > j[16, 1] > j[20, 1]


def test_global_pose_is_rigid(hand):
    rng = np.random.default_rng(1)
    rv = rng.normal(0, 0.3, (16, 3))
    T = se3.make_pose(so3.random_rotation(rng), rng.normal(0, 0.5, 3))
    a, b = hand.forward(np.eye(4), rv), hand.forward(T, rv)
    np.testing.assert_allclose(se3.transform_points(T, a.vertices), b.vertices, atol=1e-12)
    np.testing.assert_allclose(se3.transform_points(T, a.joints), b.joints, atol=1e-12)


def test_flexion_curls_toward_the_palm(hand):
    rv = np.zeros((16, 3))
    for b in FINGER_BONES["index"]:
        rv[b, 1] = np.deg2rad(60)
    tip_rest = hand.forward(np.eye(4), np.zeros((16, 3))).joints[8]
    tip = hand.forward(np.eye(4), rv).joints[8]
    assert tip[2] < tip_rest[2] - 0.03  # the palm faces -z
    # bone lengths are preserved
    j = hand.forward(np.eye(4), rv).joints
    np.testing.assert_allclose(np.linalg.norm(j[8] - j[7]), hand.bone_lengths[3], atol=1e-12)


def test_chain_weights_grow_toward_the_tip(hand):
    w, finger = hand.regions.chain_weight, hand.regions.finger
    assert np.all(w[finger < 0] == 0.0)
    assert w.min() >= 0.0 and w.max() <= 1.0
    for f, name in enumerate(FINGERS):
        bones = FINGER_BONES[name]
        means = [w[hand.vertex_bone == b].mean() for b in bones]
        assert means[0] < means[1] < means[2], name
    # batched forward over frames
    st = hand.forward(np.tile(np.eye(4), (3, 1, 1)), np.zeros((3, 16, 3)))
    assert st.vertices.shape == (3, hand.num_vertices, 3) and st.joints[:, FINGERTIP_KEYPOINTS].shape == (3, 5, 3)
