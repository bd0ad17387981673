"""The keyframe memory pool: quality q_t, the insertion rule (threshold + new view), top-K selection by s(k,t),
cached keyframe-keyframe matches and bounded storage."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import K_DEFAULT, motion_poses, render_observation
from test_coarse import textured_observation

from egoaero.geometry import se3, so3
from egoaero.object.coarse import CoarseConfig, FeatureMatcher, FrameFeatures
from egoaero.object.memory_pool import Keyframe, MemoryPool, MemoryPoolConfig, view_direction
from egoaero.object.observation import empty_observation

NO_FEATURES = FrameFeatures(np.zeros((0, 128), np.float32), np.zeros((0, 3)), np.zeros((0, 3)))
MATCHER = FeatureMatcher(CoarseConfig())
BASE = motion_poses(1)[0]  # object 0.4 m in front of the camera, three faces in view


def camera_rotated(T: np.ndarray, axis: str, deg: float) -> np.ndarray:
    """T turned by `deg` about the camera's x (a new view) or z (roll about the optical axis) axis."""
    w = {"x": [1.0, 0.0, 0.0], "z": [0.0, 0.0, 1.0]}[axis]
    out = T.copy()
    out[:3, :3] = so3.exp(np.radians(deg) * np.array(w)) @ T[:3, :3]
    return out


def measured_observation(area: int, depth_ratio: float, hand_occlusion: float):
    """An observation carrying only the three measured quality inputs (no pixels)."""
    obs = empty_observation(0, (640, 480), K_DEFAULT)
    obs.area, obs.depth_ratio, obs.hand_occlusion = area, depth_ratio, hand_occlusion
    return obs


def keyframe(frame: int, pose: np.ndarray, quality: float = 1.0, fixed: bool = False, obs=None) -> Keyframe:
    obs = measured_observation(1000, 1.0, 0.0) if obs is None else obs
    return Keyframe(frame, obs, NO_FEATURES, pose, quality, fixed)


# -- q_t -----------------------------------------------------------------------------------------------------------

def test_quality_is_the_weighted_sum_of_area_depth_view_and_occlusion():
    pool = MemoryPool(MemoryPoolConfig())
    # Empty pool: every view is new (C = 1); the first area is the reference (A = 1).
    q = pool.quality(measured_observation(1000, 0.9, 0.2), BASE)
    assert q == pytest.approx(1.0 * 1.0 + 0.5 * 0.9 + 0.5 * 1.0 - 1.0 * 0.2)
    pool.insert(keyframe(0, BASE, q, fixed=True), MATCHER)
    # Half the reference area, 10 deg from the keyframe's view (C = 10 / 20).
    q = pool.quality(measured_observation(500, 0.8, 0.1), camera_rotated(BASE, "x", 10.0))
    assert q == pytest.approx(1.0 * 0.5 + 0.5 * 0.8 + 0.5 * 0.5 - 1.0 * 0.1)
    # Roll about the optical axis shows nothing new (C = 0); 40 deg saturates C at 1.
    assert pool.quality(measured_observation(1000, 1.0, 0.0), camera_rotated(BASE, "z", 40.0)) \
        == pytest.approx(1.0 + 0.5)
    assert pool.quality(measured_observation(1000, 1.0, 0.0), camera_rotated(BASE, "x", 40.0)) \
        == pytest.approx(1.0 + 0.5 + 0.5)
    # A larger object region raises the reference: A is relative to the largest area seen so far.
    pool.quality(measured_observation(4000, 1.0, 0.0), BASE)
    assert pool.reference_area == 4000
    assert pool.quality(measured_observation(1000, 1.0, 0.0), BASE) == pytest.approx(0.25 + 0.5)


def test_quality_uses_the_configured_weights():
    cfg = MemoryPoolConfig(alpha_v=2.0, alpha_d=0.1, alpha_theta=3.0, alpha_h=0.5, complementarity_deg=40.0)
    pool = MemoryPool(cfg)
    pool.insert(keyframe(0, BASE, fixed=True), MATCHER)
    pool.reference_area = 2000
    q = pool.quality(measured_observation(1500, 0.6, 0.4), camera_rotated(BASE, "x", 10.0))
    assert q == pytest.approx(2.0 * 0.75 + 0.1 * 0.6 + 3.0 * 0.25 - 0.5 * 0.4)


# -- insertion rule ------------------------------------------------------------------------------------------------

def test_view_direction_is_the_optical_axis_in_the_object_frame():
    np.testing.assert_allclose(view_direction(BASE), BASE[:3, :3].T @ [0.0, 0.0, 1.0])
    # The object's centre seen through the camera: the view direction points from the camera into the object.
    T = se3.make_pose(np.eye(3), np.array([0.0, 0.0, 0.5]))
    np.testing.assert_allclose(view_direction(T), [0.0, 0.0, 1.0])


def test_should_insert_needs_quality_and_a_new_view():
    pool = MemoryPool(MemoryPoolConfig())  # threshold 0.5, min_view_deg 5
    assert pool.min_view_angle_deg(BASE) == np.inf and pool.should_insert(0.5, BASE)
    pool.insert(keyframe(0, BASE, fixed=True), MATCHER)
    three, ten = camera_rotated(BASE, "x", 3.0), camera_rotated(BASE, "x", 10.0)
    assert pool.min_view_angle_deg(three) == pytest.approx(3.0)
    assert pool.min_view_angle_deg(ten) == pytest.approx(10.0)
    assert not pool.should_insert(1.5, three)       # too close to an existing view, however good
    assert pool.should_insert(1.5, ten)
    assert pool.should_insert(0.5, ten)             # the threshold itself passes
    assert not pool.should_insert(0.49, ten)        # below the threshold
    roll = camera_rotated(BASE, "z", 40.0)          # roll about the optical axis alone: the same view
    assert pool.min_view_angle_deg(roll) == pytest.approx(0.0, abs=1e-6)
    assert not pool.should_insert(1.5, roll)
    assert pool.should_insert(1.5, camera_rotated(roll, "x", 10.0))
    # A translation alone is no new view either.
    shifted = BASE.copy()
    shifted[:3, 3] += [0.05, 0.02, 0.1]
    assert not pool.should_insert(1.5, shifted)


# -- selection -----------------------------------------------------------------------------------------------------

def test_selection_scores_and_top_k_order():
    cfg = MemoryPoolConfig(top_k=3)
    pool = MemoryPool(cfg)
    angles = [0.0, 40.0, 5.0, 20.0, 60.0]
    qualities = [1.0, 1.9, 0.2, 1.2, 1.5]
    for f, (a, q) in enumerate(zip(angles, qualities)):
        pool.keyframes.append(keyframe(f, camera_rotated(BASE, "x", a), q))
    current = camera_rotated(BASE, "x", 10.0)
    obs = measured_observation(1000, 1.0, 0.0)  # no pixels: Overlap = 0
    expected = [-0.5 * np.radians(abs(a - 10.0)) + 0.2 * q for a, q in zip(angles, qualities)]
    np.testing.assert_allclose(pool.selection_scores(obs, current), expected, atol=1e-9)
    order = list(np.argsort(expected)[::-1])
    assert [k.frame for k in pool.select(obs, current)] == order[:3]
    assert [k.frame for k in pool.select(obs, current, k=10)] == order
    assert MemoryPool(cfg).select(obs, current) == []


def test_select_with_k_zero_selects_nothing():
    pool = MemoryPool(MemoryPoolConfig(top_k=3))
    for f in range(4):
        pool.keyframes.append(keyframe(f, camera_rotated(BASE, "x", 10.0 * f)))
    assert pool.select(measured_observation(1000, 1.0, 0.0), BASE, k=0) == []


@pytest.fixture(scope="module")
def spread_views():
    """Frames 0, 10, 19 and 20 of motion_poses (2 deg, 3 mm per frame) and their observations."""
    poses = motion_poses(21)
    return poses, {t: render_observation(poses[t], t) for t in (0, 10, 19, 20)}


def test_overlap_is_the_share_of_keyframe_points_on_the_current_surface(spread_views):
    poses, obs = spread_views
    pool = MemoryPool(MemoryPoolConfig())
    kf = keyframe(19, poses[19], obs=obs[19])
    assert pool.overlap(kf, obs[19], poses[19]) == 1.0  # the frame itself
    assert pool.overlap(kf, obs[20], poses[20]) > 0.85  # the next frame, at its true pose
    far = poses[20].copy()
    far[:3, 3] += [0.03, 0.0, 0.0]
    assert pool.overlap(kf, obs[20], far) < 0.2  # a wrong coarse pose finds little of the keyframe
    behind = poses[20].copy()
    behind[:3, 3] += [0.0, 0.0, 0.03]  # right pixels, wrong depth: not the same surface
    assert pool.overlap(kf, obs[20], behind) < 0.05
    assert pool.overlap(keyframe(0, poses[0]), obs[20], poses[20]) == 0.0  # a keyframe without points


def test_select_prefers_the_keyframes_that_see_what_the_current_frame_sees(spread_views):
    poses, obs = spread_views
    pool = MemoryPool(MemoryPoolConfig())
    for t in (0, 10, 20):
        pool.keyframes.append(keyframe(t, poses[t], quality=1.0, obs=obs[t]))
    assert [k.frame for k in pool.select(obs[19], poses[19])] == [20, 10, 0]
    assert [k.frame for k in pool.select(obs[19], poses[19], k=1)] == [20]


# -- cached matches and bounded storage ----------------------------------------------------------------------------

def test_insert_caches_only_matches_consistent_with_the_keyframe_poses():
    poses = motion_poses(4)
    a = textured_observation(poses[0], 0)
    b = textured_observation(poses[3], 3)
    matcher = FeatureMatcher(CoarseConfig())
    pool = MemoryPool(MemoryPoolConfig())
    pool.insert(Keyframe(0, a, matcher.extract(a), poses[0], 1.0, fixed=True), matcher)
    pool.insert(Keyframe(3, b, matcher.extract(b), poses[3], 1.0), matcher)
    assert list(pool.pair_matches) == [(3, 0)]
    pb, pa = pool.pair_matches[(3, 0)]  # camera-frame points of keyframe 3 and of keyframe 0
    assert len(pa) >= 80
    moved = se3.transform_points(poses[0] @ se3.inverse(poses[3]), pb)
    assert np.all(np.linalg.norm(moved - pa, axis=1) < MemoryPoolConfig().match_consistency_mm * 1e-3)
    assert np.median(np.linalg.norm(moved - pa, axis=1)) < 0.0015
    # A keyframe whose pose is 5 cm off: its matches contradict the poses, nothing is cached.
    c = textured_observation(poses[2], 2)
    wrong = poses[2].copy()
    wrong[:3, 3] += [0.05, 0.0, 0.0]
    pool.insert(Keyframe(2, c, matcher.extract(c), wrong, 1.0), matcher)
    assert (2, 0) not in pool.pair_matches and (2, 3) not in pool.pair_matches and len(pool) == 3


def test_eviction_drops_the_most_redundant_view_and_keeps_the_fixed_keyframe():
    pool = MemoryPool(MemoryPoolConfig(max_keyframes=4))
    # The canonical keyframe has the lowest quality of all and a near-duplicate view: it stays anyway.
    for f, (deg, q, fixed) in enumerate([(0.0, 0.1, True), (2.0, 0.5, False), (30.0, 0.8, False),
                                         (50.0, 0.9, False)]):
        pool.insert(keyframe(f, camera_rotated(BASE, "x", deg), q, fixed), MATCHER)
    pool.pair_matches = {(1, 0): (np.zeros((3, 3)), np.zeros((3, 3))), (3, 1): (np.zeros((3, 3)),) * 2,
                         (3, 2): (np.zeros((3, 3)),) * 2}
    pool.insert(keyframe(4, camera_rotated(BASE, "x", 90.0), 1.0), MATCHER)
    assert [k.frame for k in pool.keyframes] == [0, 2, 3, 4]  # frame 1 (2 deg from the fixed one) went
    assert list(pool.pair_matches) == [(3, 2)]                # and its cached matches with it
    # Closest pair now 30/50 deg: the lower-quality one of the two (30 deg, q 0.8) goes.
    pool.insert(keyframe(5, camera_rotated(BASE, "x", 130.0), 1.0), MATCHER)
    assert [k.frame for k in pool.keyframes] == [0, 3, 4, 5]
    rng = np.random.default_rng(0)
    for f in range(6, 30):
        pool.insert(keyframe(f, camera_rotated(BASE, "x", rng.uniform(-180, 180)), rng.uniform(0.5, 2)), MATCHER)
        assert len(pool) == 4 and pool.keyframes[0].frame == 0 and pool.keyframes[0].fixed
    assert sum(k.fixed for k in pool.keyframes) == 1
