"""The trackers on rendered, textured sequences (memory pool, frame-to-frame), loss and re-localisation, the
offline gap filling with and without the hand's motion, and the hand prior itself."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import HEIGHT, K_DEFAULT, WIDTH, HandRect, box_and_cylinder_mesh, motion_poses, render_depth
from test_coarse import textured_observation

from egoaero.geometry import se3, so3
from egoaero.object.hand_prior import PALM_KEYPOINTS, HandMotionPrior, HandPriorConfig
from egoaero.object.observation import ObservationConfig, canonical_pose, observe
from egoaero.object.motion import HeadMotion
from egoaero.object.result import FrameResult, TrackStatus
from egoaero.object.gaps import fill_gaps
from egoaero.object.tracker import FrameToFrameTracker, IcpBaseline, MemoryPoolTracker, TrackerConfig, \
    _MotionModel, make_tracker

N_FRAMES = 25
HIDDEN = range(10, 15)  # five frames without an object mask while the object keeps moving


def pose_errors(T_est: np.ndarray, T_gt: np.ndarray, T_est0: np.ndarray, T_gt0: np.ndarray) -> tuple[float, float]:
    """Rotation (deg) and translation (mm) error of an object(canonical)-to-camera pose, as in test_icp: the truth
    for the estimate is T_gt C with C = T_gt0^-1 T_est0 the fixed offset of the tracker's canonical frame."""
    E = se3.inverse(T_gt @ se3.inverse(T_gt0) @ T_est0) @ T_est
    return float(np.degrees(so3.angle(E[:3, :3]))), float(1e3 * np.linalg.norm(E[:3, 3]))


def track(tracker, observations) -> list[FrameResult]:
    return [tracker.track(o) for o in observations]


@pytest.fixture(scope="module")
def poses() -> np.ndarray:
    """(25,4,4) object-to-camera truth: 2 deg and 3 mm per frame."""
    return motion_poses(N_FRAMES)


@pytest.fixture(scope="module")
def easy(poses):
    """The textured box + cylinder in every frame, and the memory-pool tracker's results on it."""
    observations = [textured_observation(T, t) for t, T in enumerate(poses)]
    tracker = make_tracker(TrackerConfig())
    return observations, tracker, track(tracker, observations)


@pytest.fixture(scope="module")
def hidden(poses):
    """The same motion with the object mask empty in frames 10-14, and the memory-pool tracker's results."""
    observations = [textured_observation(T, t, empty_mask=t in HIDDEN) for t, T in enumerate(poses)]
    return observations, track(make_tracker(TrackerConfig()), observations)


def assert_accurate(results, poses, frames, max_deg: float, max_mm: float) -> None:
    for t in frames:
        rot, trans = pose_errors(results[t].pose, poses[t], results[0].pose, poses[0])
        assert rot < max_deg and trans < max_mm, f"frame {t}: {rot:.2f} deg, {trans:.2f} mm"


# -- the memory-pool tracker ---------------------------------------------------------------------------------------

def test_memory_pool_tracker_tracks_every_frame(easy, poses):
    observations, tracker, results = easy
    assert isinstance(tracker, MemoryPoolTracker)
    assert results[0].status == TrackStatus.INITIALIZED
    np.testing.assert_allclose(results[0].pose, canonical_pose(observations[0]))
    assert [r.status for r in results[1:]] == [TrackStatus.TRACKED] * (N_FRAMES - 1)
    assert_accurate(results, poses, range(N_FRAMES), 1.5, 2.0)
    for r in results[1:]:
        assert r.residual_mm < 1.0 and r.inlier_ratio > 0.9 and r.matches > 50 and 0.5 < r.confidence <= 1.0
    # 48 deg of rotation in all: new views entered the pool, never more than it may hold, the first one fixed.
    assert 2 <= len(tracker.pool) <= TrackerConfig().memory_pool.max_keyframes
    assert tracker.pool.keyframes[0].frame == 0 and tracker.pool.keyframes[0].fixed
    assert tracker.field is not None and tracker.field.ready
    assert set(tracker.timing) >= {"features", "coarse", "pose_graph"}


def test_memory_pool_tracker_is_deterministic(easy, poses):
    _, _, first = easy
    again = track(make_tracker(TrackerConfig()), [textured_observation(T, t) for t, T in enumerate(poses[:12])])
    for a, b in zip(first, again):
        assert a.status == b.status
        np.testing.assert_array_equal(a.pose, b.pose)


def test_empty_masks_are_lost_and_the_tracker_relocalizes_after_them(hidden, poses):
    observations, results = hidden
    for t in HIDDEN:
        r = results[t]
        assert r.status == TrackStatus.LOST and r.pose is None and r.reason == "no_object" and r.confidence == 0
    assert [r.status for r in results[1:10]] == [TrackStatus.TRACKED] * 9
    # The object moved 12 deg and 18 mm while hidden: it is matched back against the pool within three frames,
    # frames before that are flagged (no pose), never guessed.
    back = next(t for t in range(15, N_FRAMES) if results[t].pose is not None)
    assert back <= 17 and results[back].status == TrackStatus.RELOCALIZED
    assert all(results[t].status == TrackStatus.REJECTED for t in range(15, back))
    assert all(results[t].status == TrackStatus.TRACKED for t in range(back + 1, N_FRAMES))
    assert_accurate(results, poses, [t for t in range(N_FRAMES) if results[t].pose is not None], 1.5, 2.0)


def test_a_relocalization_the_camera_sees_through_is_rejected(easy, poses):
    """The object in front of a table 5 cm behind it. Its model slid 6 cm sideways would cover table pixels the
    camera sees: as a re-localisation that pose is rejected (the crop the pose graph works in cannot show it).
    Where a hand in front covers that place, nothing tells either way."""
    _, tracker, results = easy
    t = N_FRAMES - 1
    depth, obj = render_depth(box_and_cylinder_mesh(), poses[t], K_DEFAULT, (WIDTH, HEIGHT))
    table = np.where(obj, depth, depth[obj].max() + 0.05).astype(np.float32)
    rgb = np.full((HEIGHT, WIDTH, 3), 128, np.uint8)
    right = results[t].pose
    slid = se3.make_pose(right[:3, :3], right[:3, 3] + [0.06, 0.0, 0.0])
    obs = observe(t, rgb, table, K_DEFAULT, obj, None, ObservationConfig())
    assert tracker._seen_through(obs, right) < 0.05 and tracker._seen_through(obs, slid) > 0.5
    seen = tracker._seen_through(obs, slid)
    assert tracker._check(slid, None, 1.0, 1.0, 5, True, seen) == "seen_through"
    assert tracker._check(slid, None, 1.0, 1.0, 1, False, seen) == ""  # tracking has the jump gate instead
    hand = np.zeros((HEIGHT, WIDTH), bool)
    cols = np.flatnonzero(obj.any(axis=0))
    hand[:, cols.max() + 1:] = True
    nearer = np.where(hand, depth[obj].min() - 0.03, table).astype(np.float32)
    covered = observe(t, rgb, nearer, K_DEFAULT, obj, hand, ObservationConfig())
    assert tracker._seen_through(covered, slid) < 0.05


def test_a_sliver_of_the_object_is_not_enough_to_relocalize(poses):
    """After the loss the object first shows as a strip at the occluder's edge, a few per cent of its surface: no
    pose from that (reason little_visible); the tracker re-localises once enough of it is back in view."""
    sliver = range(15, 18)
    observations = []
    for t, T in enumerate(poses):
        obs = textured_observation(T, t, empty_mask=t in HIDDEN)
        if t in sliver:
            full = obs.offset[1] + np.flatnonzero(obs.object_mask.any(axis=0))
            obs = textured_observation(T, t, hand=HandRect(0, HEIGHT, 0, int(full.max()) - 16))
        observations.append(obs)
    tracker = make_tracker(TrackerConfig())
    results = track(tracker, observations)
    for t in sliver:
        share = observations[t].surface_area / tracker.pool.median_surface_area()
        assert observations[t].valid.sum() >= TrackerConfig().gates.min_points and share < 0.1
        assert results[t].status == TrackStatus.REJECTED and results[t].reason == "little_visible"
    back = next(t for t in range(18, N_FRAMES) if results[t].pose is not None)
    assert back <= 20 and results[back].status == TrackStatus.RELOCALIZED
    assert_accurate(results, poses, [t for t in range(N_FRAMES) if results[t].pose is not None], 1.5, 2.0)


def test_uninitialized_tracker_waits_for_a_reliable_first_view(poses):
    tracker = make_tracker(TrackerConfig())
    far = poses[0].copy()
    far[:3, 3] *= 5.0  # 2 m away: about 430 object pixels, under init_min_area (800)
    r = tracker.track(textured_observation(far, 0))
    assert r.status == TrackStatus.LOST and r.reason == "not_initialized" and r.pose is None
    r = tracker.track(textured_observation(poses[1], 1, empty_mask=True))
    assert r.status == TrackStatus.LOST and r.reason == "no_object"
    first = textured_observation(poses[2], 2)
    r = tracker.track(first)
    assert r.status == TrackStatus.INITIALIZED
    np.testing.assert_allclose(r.pose, canonical_pose(first))


def test_a_pose_jump_is_rejected_and_tracking_continues(easy, poses):
    observations, _, _ = easy
    tracker = make_tracker(TrackerConfig())
    results = track(tracker, observations[:8])
    teleported = poses[8].copy()
    teleported[:3, 3] += [0.05, 0.0, 0.0]  # 5 cm in one frame: beyond the 2 cm jump gate
    r = tracker.track(textured_observation(teleported, 8))
    assert r.status == TrackStatus.REJECTED and r.pose is None and r.reason and r.confidence == 0.0
    r = tracker.track(observations[9])
    assert r.status == TrackStatus.TRACKED
    rot, trans = pose_errors(r.pose, poses[9], results[0].pose, poses[0])
    assert rot < 1.5 and trans < 2.0


def test_a_frame_showing_a_side_no_keyframe_saw_is_checked_against_the_previous_frame(easy):
    """The pool's insertion check counts the feature matches to the keyframes that share the frame's view. Turned
    135 deg away from every keyframe, their matches are strays that agree with no pose, and the previous frame's
    matches decide (else the pool could never grow past its first views); within a keyframe's view, its matches
    decide even where the previous frame's agree."""
    from egoaero.object.coarse import FrameFeatures
    from egoaero.object.memory_pool import view_direction

    _, tracker, _ = easy
    prev, keyframe = tracker.prev, tracker.pool.keyframes[-1]
    n = min(len(prev.features), len(keyframe.features), 40)

    def seen_at(pose: np.ndarray) -> FrameFeatures:
        """The previous frame's first n features as a frame at `pose` sees them: matched to them, they agree."""
        points = se3.transform_points(pose @ se3.inverse(prev.pose), prev.features.points[:n])
        return FrameFeatures(prev.features.descriptors[:n], points, prev.features.normals[:n])

    chain = np.stack([np.arange(n), np.arange(n)], axis=1)
    stray = np.stack([np.arange(n), (7 * np.arange(n) + 3) % len(keyframe.features)], axis=1)
    references = [(keyframe, stray), (None, chain)]
    axis = np.cross(view_direction(prev.pose), [1.0, 0.0, 0.0])
    turned = prev.pose @ se3.make_pose(so3.exp(np.radians(135.0) * axis / np.linalg.norm(axis)), np.zeros(3))
    assert min(np.degrees(np.arccos(view_direction(turned) @ view_direction(k.pose))) for k in tracker.pool.keyframes
               ) > TrackerConfig().gates.insert_overlap_deg
    assert tracker._memory_agrees(seen_at(turned), turned, references)
    assert not tracker._memory_agrees(seen_at(prev.pose), turned, references)  # the chain disagrees as well
    assert not tracker._memory_agrees(seen_at(prev.pose), prev.pose, references)  # the keyframe's view: strays


def test_a_sliver_of_the_object_does_not_join_the_pool(easy, poses):
    """Behind a hand leaving a strip of the object, the frame shows too little to match features on, so the
    consistency check passes it on nothing: its visible surface, under insert_min_surface of the memory frames'
    median, keeps it out of the pool. The whole view, with the same fit and matches, may join."""
    observations, tracker, _ = easy
    t = N_FRAMES - 1
    full = observations[t]
    cols = full.offset[1] + np.flatnonzero(full.object_mask.any(axis=0))
    strip = textured_observation(poses[t], t, hand=HandRect(0, HEIGHT, 0, int(cols.max()) - 16))
    median = tracker.pool.median_surface_area()
    assert strip.surface_area < TrackerConfig().gates.insert_min_surface * median < full.surface_area
    none = [(tracker.pool.keyframes[-1], np.zeros((0, 2), int)), (None, np.zeros((0, 2), int))]
    assert tracker._joins_pool(full, tracker.prev.features, tracker.prev.pose, none, 1.0)
    assert not tracker._joins_pool(strip, tracker.prev.features, tracker.prev.pose, none, 1.0)


@pytest.mark.parametrize("recheck_deg", [5.0, 1000.0])
def test_a_wrong_feature_consensus_is_checked_against_the_motion_prediction(easy, poses, recheck_deg):
    """Frame 8's feature consensus is turned 20 deg about the object (within the 30 deg jump gate): the start
    from the motion prediction fits better and wins; with the check off the wrong turn is kept or rejected."""
    from dataclasses import replace

    from egoaero.object.coarse import CoarseEstimate

    observations, _, _ = easy
    cfg = TrackerConfig()
    tracker = MemoryPoolTracker(replace(cfg, gates=replace(cfg.gates, recheck_deg=recheck_deg,
                                                           recheck_mm=recheck_deg)))
    results = track(tracker, observations[:8])
    c = observations[8].centroid()
    R = so3.exp(np.radians(20.0) * np.array([0.0, 1.0, 0.0]))
    truth = poses[8] @ se3.inverse(poses[0]) @ results[0].pose
    coarse = tracker._coarse

    def wrong(obs, feats, predicted, relocalizing):
        est, refs = coarse(obs, feats, predicted, relocalizing)
        return CoarseEstimate(se3.make_pose(R, c - R @ c) @ truth, est.inliers, est.matches), refs

    tracker._coarse = wrong
    r = tracker.track(observations[8])
    ok = r.pose is not None and max(np.array(pose_errors(r.pose, poses[8], results[0].pose, poses[0]))
                                    / [1.5, 2.0]) < 1.0
    assert ok == (recheck_deg < 20.0)


# -- the baselines and the factory ---------------------------------------------------------------------------------

def test_frame_to_frame_tracker_tracks_the_easy_sequence(easy, poses):
    observations, _, _ = easy
    tracker = make_tracker(TrackerConfig(method="frame_to_frame"))
    assert isinstance(tracker, FrameToFrameTracker)
    results = track(tracker, observations)
    assert results[0].status == TrackStatus.INITIALIZED
    assert all(r.status == TrackStatus.TRACKED and r.matches > 50 for r in results[1:])
    assert_accurate(results, poses, range(N_FRAMES), 1.5, 2.0)


def test_make_tracker_builds_the_configured_method():
    assert isinstance(make_tracker(TrackerConfig(method="icp")), IcpBaseline)
    with pytest.raises(ValueError, match="memory_pool"):
        TrackerConfig(method="bundletrack")


# -- fill_gaps -----------------------------------------------------------------------------------------------------

def observed(T: np.ndarray) -> FrameResult:
    return FrameResult(T, TrackStatus.TRACKED, 0.5, 0.9, 0.8, 40)


def lost() -> FrameResult:
    return FrameResult(None, TrackStatus.LOST, reason="no_object")


def test_fill_gaps_interpolates_between_observed_frames(poses):
    Ta = poses[0]
    Tb = se3.make_pose(so3.exp(np.radians([10.0, -20.0, 30.0])) @ Ta[:3, :3], Ta[:3, 3] + [0.05, -0.02, 0.03])
    results = [lost(), observed(Ta), lost(), lost(), lost(), observed(Tb), lost(), lost()]
    out = fill_gaps(results, max_gap=30)
    assert out[0].status == TrackStatus.LOST and out[0].pose is None  # before the first observed frame
    assert [r.status for r in out[6:]] == [TrackStatus.LOST] * 2 and all(r.pose is None for r in out[6:])
    assert out[1] is results[1] and out[5] is results[5]
    assert all(out[t].status == TrackStatus.INTERPOLATED and out[t].confidence == 0.0 for t in (2, 3, 4))
    # Frame 3 is the SE(3) midpoint M: the relative motion Ta -> M, applied twice, is Ta -> Tb.
    half = se3.inverse(Ta) @ out[3].pose
    np.testing.assert_allclose(half @ half, se3.inverse(Ta) @ Tb, atol=1e-12)
    # Frames 2 and 4 sit a quarter of the way from either end: four quarter steps make the whole.
    quarter = se3.inverse(Ta) @ out[2].pose
    np.testing.assert_allclose(np.linalg.matrix_power(quarter, 4), se3.inverse(Ta) @ Tb, atol=1e-12)
    np.testing.assert_allclose(out[4].pose, Ta @ quarter @ quarter @ quarter, atol=1e-12)
    assert results[3].status == TrackStatus.LOST and results[3].pose is None  # the input is not modified


def test_fill_gaps_leaves_gaps_longer_than_max_gap(poses):
    results = [observed(poses[0])] + [lost()] * 4 + [observed(poses[5])]
    assert all(r.pose is None for r in fill_gaps(results, max_gap=3)[1:5])
    assert all(r.status == TrackStatus.INTERPOLATED for r in fill_gaps(results, max_gap=4)[1:5])


def test_fill_gaps_on_the_tracked_hidden_sequence(hidden, poses):
    _, results = hidden
    out = fill_gaps(results, TrackerConfig().max_gap)
    assert all(out[t].status == TrackStatus.INTERPOLATED for t in HIDDEN)
    # The true motion is a constant screw, so interpolation is close to it.
    assert_accurate(out, poses, HIDDEN, 1.5, 2.0)


def curved_motion(n: int) -> np.ndarray:
    """(n,4,4) object-to-camera poses accelerating along an arc: rotation angle and arc position grow as t^2,
    so the SE(3) interpolation between two frames misses the frames in between."""
    poses = np.empty((n, 4, 4))
    for t in range(n):
        s = (t / (n - 1)) ** 2
        R = so3.exp(np.radians(60.0 * s) * np.array([0.0, 1.0, 0.0])) @ motion_poses(1)[0, :3, :3]
        centre = np.array([0.0, 0.0, 0.45]) + 0.1 * np.array([np.sin(2.0 * s), 0.0, -np.cos(2.0 * s) + 1.0])
        poses[t] = se3.make_pose(R, centre)
    return poses


def hand_riding_with(poses: np.ndarray, valid: np.ndarray | None = None, smooth_frames: int = 0
                     ) -> HandMotionPrior:
    """A hand track whose joints are fixed in the object frame (a rigid grasp), camera frame, metres. A noise-free
    palm needs no smoothing (smooth_frames 0): its motion is then exactly the object's."""
    rng = np.random.default_rng(0)
    joints_obj = rng.normal(0.0, 0.04, (21, 3)) + [0.0, 0.06, 0.0]
    joints = np.stack([se3.transform_points(T, joints_obj) for T in poses])
    return HandMotionPrior(joints, np.ones(len(poses), bool) if valid is None else valid,
                           HandPriorConfig(smooth_frames=smooth_frames))


def test_fill_gaps_follows_the_palm_of_a_carrying_hand():
    truth = curved_motion(7)
    results = [observed(truth[0])] + [lost() for _ in range(5)] + [observed(truth[6])]
    plain = fill_gaps(results, 30)
    plain_err = max(pose_errors(plain[t].pose, truth[t], truth[0], truth[0])[1] for t in range(1, 6))
    assert plain_err > 10.0  # interpolation alone cuts the corner of the arc
    carried = fill_gaps(results, 30, hand=hand_riding_with(truth))
    for t in range(1, 6):
        assert carried[t].status == TrackStatus.INTERPOLATED
        rot, trans = pose_errors(carried[t].pose, truth[t], truth[0], truth[0])
        assert rot < 1e-6 and trans < 1e-6, f"frame {t}: {rot} deg, {trans} mm"
    # A palm moving some other way (the arc backwards) is not carrying the object: plain interpolation.
    other = hand_riding_with(truth[::-1])
    for t in range(1, 6):
        np.testing.assert_allclose(fill_gaps(results, 30, hand=other)[t].pose, plain[t].pose, atol=1e-12)
    # A frame without a hand estimate inside the gap is interpolated between its palm-followed neighbours.
    valid = np.ones(7, bool)
    valid[3] = False
    partial = fill_gaps(results, 30, hand=hand_riding_with(truth, valid))
    np.testing.assert_allclose(partial[3].pose, se3.interpolate(truth[2], truth[4], 0.5), atol=1e-12)
    assert pose_errors(partial[3].pose, truth[3], truth[0], truth[0])[1] < 0.5 * plain_err
    assert pose_errors(partial[2].pose, truth[2], truth[0], truth[0])[1] < 1e-6


def test_fill_gaps_follows_the_palm_from_the_nearest_frame_with_a_hand():
    """The estimator misses the hand where the object reappears: the frame after the gap has no hand estimate,
    so the palm is followed backward from the next observed frame that has one."""
    truth = curved_motion(9)
    results = [observed(truth[0])] + [lost() for _ in range(5)] + [observed(truth[t]) for t in (6, 7, 8)]
    valid = np.ones(9, bool)
    valid[6] = False
    out = fill_gaps(results, 30, hand=hand_riding_with(truth, valid))
    for t in range(1, 6):
        rot, trans = pose_errors(out[t].pose, truth[t], truth[0], truth[0])
        assert rot < 1e-6 and trans < 1e-6, f"frame {t}: {rot} deg, {trans} mm"
    # Too far: no observed frame with a hand within anchor_search of the gap's end, plain interpolation.
    valid[7:] = False
    plain = fill_gaps(results, 30)
    far = fill_gaps(results, 30, hand=hand_riding_with(truth, valid))
    for t in range(1, 6):
        np.testing.assert_allclose(far[t].pose, plain[t].pose, atol=1e-12)


def test_fill_gaps_blends_the_palm_paths_from_both_ends():
    """The last end pose disagrees with the palm by 6 mm (object frame, within carried_mm): the path forward from
    the first end and the path backward from the last are blended, spreading the mismatch evenly over the gap."""
    truth = curved_motion(7)
    delta = np.array([0.006, -0.002, 0.001])
    results = [observed(truth[0])] + [lost() for _ in range(5)] + [observed(truth[6] @ se3.make_pose(np.eye(3),
                                                                                                      delta))]
    out = fill_gaps(results, 30, hand=hand_riding_with(truth))
    for t in range(1, 6):
        np.testing.assert_allclose(out[t].pose, truth[t] @ se3.make_pose(np.eye(3), delta * t / 6), atol=1e-12)


def test_fill_gaps_does_not_rest_an_object_carried_on_both_sides_of_the_gap():
    """A pour: the object is lifted 10 cm while hidden and put back. Resting through the gap lands as near the
    observed end pose (the palm misses it by 2 mm), but the object was seen moving with the palm before and after
    the gap, so the palm is followed; seen still before it (a hand reaching for it), resting is kept."""
    x = np.r_[0.0, 0.01, 0.02, 0.03, 0.06, 0.10, 0.13, 0.10, 0.06, 0.032, 0.022, 0.012, 0.002]
    truth = np.stack([se3.make_pose(np.eye(3), [v, 0.0, 0.45]) for v in x])
    seen = truth.copy()
    seen[9:, 0, 3] -= 0.002  # the observed end sits where the object rested, 2 mm from where the palm brought it
    results = [observed(seen[t]) if not 4 <= t <= 8 else lost() for t in range(13)]
    out = fill_gaps(results, 30, hand=hand_riding_with(truth))
    for t in range(4, 9):
        assert pose_errors(out[t].pose, truth[t], truth[0], truth[0])[1] < 2.0
    # The palm moves in before the gap while the object stands: not carried on both sides, resting lands nearer.
    palm = truth.copy()
    palm[:4, 0, 3] = np.r_[-0.03, -0.02, -0.01, 0.0] + x[3]
    reaching = [observed(seen[3]) if t < 4 else r for t, r in enumerate(results)]
    out = fill_gaps(reaching, 30, hand=hand_riding_with(palm))
    for t in range(4, 9):
        np.testing.assert_allclose(out[t].pose, seen[3], atol=1e-9)


# -- the hand prior ------------------------------------------------------------------------------------------------

def test_hand_prior_propagates_a_carried_pose_exactly():
    truth = curved_motion(7)
    hand = hand_riding_with(truth)
    np.testing.assert_allclose(hand.motion(1, 5), truth[5] @ se3.inverse(truth[1]), atol=1e-12)
    np.testing.assert_allclose(hand.propagate(truth[2], 2, 6), truth[6], atol=1e-12)
    assert hand.carried([(t, truth[t]) for t in range(7)])
    # The object stays while the palm moves: not carried.
    assert not hand.carried([(t, truth[0]) for t in range(7)])
    # A palm that barely moves says nothing (min_motion_mm), even when the object follows it.
    slow = np.stack([se3.interpolate(truth[0], truth[1], s) for s in np.linspace(0.0, 0.02, 7)])
    assert hand_riding_with(slow).carried([(t, slow[t]) for t in range(7)]) is None
    # No hand in a frame: no motion, no propagation.
    valid = np.ones(7, bool)
    valid[4] = False
    gappy = hand_riding_with(truth, valid)
    assert gappy.motion(0, 4) is None and gappy.propagate(truth[0], 0, 4) is None
    assert gappy.motion(0, 7) is None  # outside the track
    assert len(PALM_KEYPOINTS) == 5 and PALM_KEYPOINTS[0] == 0


def test_hand_prior_smoothing_averages_the_estimator_jitter_out_of_the_palm_motion():
    """Each frame's palm jitters by a random turn of 4 deg about the wrist (a monocular estimator's root
    orientation): averaging the keypoints over a frame either side shrinks the error of a 10-frame carry, and
    a frame without a hand is left out of its neighbours' averages."""
    truth = curved_motion(40)
    rng = np.random.default_rng(3)
    joints_obj = rng.normal(0.0, 0.04, (21, 3)) + [0.0, 0.06, 0.0]
    wrist = joints_obj[0]
    turns = so3.exp(rng.normal(0.0, np.radians(4.0), (len(truth), 3)))
    jitter = [se3.make_pose(R, wrist - R @ wrist) for R in turns]  # turned about the wrist, not the object
    joints = np.stack([se3.transform_points(T @ J, joints_obj) for T, J in zip(truth, jitter)])
    valid = np.ones(len(truth), bool)

    def carry_error(smooth_frames: int) -> float:
        hand = HandMotionPrior(joints, valid, HandPriorConfig(smooth_frames=smooth_frames))
        return float(np.mean([pose_errors(hand.propagate(truth[a], a, a + 10), truth[a + 10], truth[0], truth[0])[1]
                              for a in range(1, 28)]))

    assert carry_error(1) < 0.75 * carry_error(0)
    valid[20] = False
    joints[20] = 1e3  # a missed frame's zeros (or anything) must not leak into frames 19 and 21
    hand = HandMotionPrior(joints, valid, HandPriorConfig(smooth_frames=1))
    np.testing.assert_allclose(hand.palm[21], joints[21:23, list(PALM_KEYPOINTS)].mean(axis=0), atol=1e-12)
    assert not hand.has(20)


def test_hand_prior_carry_test_ignores_rotation_and_frames_without_a_hand():
    truth = curved_motion(7)
    # The tracked rotation is wrong (a textureless ball's spin): still carried, judged by the origin's path.
    spun = [(t, truth[t] @ se3.make_pose(so3.exp(np.array([0.0, 0.0, 0.1 * t])), np.zeros(3))) for t in range(7)]
    assert hand_riding_with(truth).carried(spun)
    # The estimator missed the hand in the window's first frames: the test uses the frames that have it.
    valid = np.ones(7, bool)
    valid[:2] = False
    assert hand_riding_with(truth, valid).carried([(t, truth[t]) for t in range(7)])
    # The tolerance grows with how far the palm carried the origin over the window (frames 1-6): 0.35 of it, at
    # least carried_mm.
    hand = hand_riding_with(truth)
    travel = 1e3 * np.linalg.norm(truth[6, :3, 3] - truth[1, :3, 3])
    assert 0.35 * travel > 15.0
    off = np.array([0.0, 0.0, 1.0]) * 1e-3 * 0.35 * travel
    near = [(t, truth[t]) for t in range(6)] + [(6, se3.make_pose(truth[6, :3, :3], truth[6, :3, 3] + 0.9 * off))]
    far = [(t, truth[t]) for t in range(6)] + [(6, se3.make_pose(truth[6, :3, :3], truth[6, :3, 3] + 1.1 * off))]
    assert hand.carried(near) and not hand.carried(far)


def test_hand_prior_carry_test_measures_motion_in_the_world_not_in_the_moving_camera():
    """The head pans 2 cm per frame while a hand reaches 2 mm per frame towards an object standing on the table.
    In the camera frame the palm and the object move together (everything in view does); in the world only the
    palm moves: not carried. A hand that does carry the object while the head pans still is."""
    n = 7
    camera = np.stack([se3.make_pose(so3.exp(np.array([0.0, 0.01 * t, 0.0])), [0.02 * t, 0.0, 0.0])
                       for t in range(n)])  # camera-to-world
    standing = se3.make_pose(np.eye(3), [0.0, 0.0, 0.45])  # object-to-world
    seen = np.stack([se3.inverse(C) @ standing for C in camera])  # object-to-camera
    reach = np.stack([se3.make_pose(np.eye(3), [0.002 * t, 0.0, 0.0]) for t in range(n)])
    palm_seen = np.stack([se3.inverse(C) @ R @ standing for C, R in zip(camera, reach)])
    hand, head = hand_riding_with(palm_seen), HeadMotion(camera)
    history = [(t, seen[t]) for t in range(n)]
    assert hand.carried(history)  # what the camera-frame test concluded
    assert not hand.carried(history, head)
    lifted = np.stack([se3.inverse(C) @ se3.make_pose(np.eye(3), [0.0, -0.01 * t, 0.45])
                       for t, C in enumerate(camera)])
    assert hand_riding_with(lifted).carried([(t, lifted[t]) for t in range(n)], head)
    # A wrist turning about itself swings a handle held 10 cm away: the palm's keypoints barely move, the
    # handle's origin travels 5 cm. The palm's turn is what carried it.
    pivot = np.array([0.0, 0.0, 0.45])
    swing = np.stack([se3.make_pose(so3.exp(np.array([0.0, 0.0, 0.1 * t])), pivot - so3.exp(
        np.array([0.0, 0.0, 0.1 * t])) @ pivot) for t in range(n)])  # turns about the pivot
    handle = np.stack([S @ se3.make_pose(np.eye(3), pivot + [0.1, 0.0, 0.0]) for S in swing])
    joints_local = np.random.default_rng(1).normal(0.0, 0.01, (21, 3)) + pivot  # the palm, around the pivot
    joints = np.stack([se3.transform_points(S, joints_local) for S in swing])
    palm = HandMotionPrior(joints, np.ones(n, bool), HandPriorConfig(smooth_frames=0))
    assert 1e3 * np.linalg.norm(palm.palm[6].mean(axis=0) - palm.palm[1].mean(axis=0)) < 10.0
    assert palm.carried([(t, handle[t]) for t in range(n)])


def test_a_palm_pausing_with_the_object_keeps_the_carry_and_one_leaving_it_releases_it():
    """Carried for 7 frames, then held still for 6 (the hand pauses before turning it): the pause tells nothing,
    so the carry holds. Then the palm moves on while the object stays: released after release_after frames."""
    moving = curved_motion(7)
    truth = np.concatenate([moving, np.repeat(moving[-1:], 6, axis=0)])
    palm = np.concatenate([truth, np.stack([se3.make_pose(np.eye(3), [0.02 * k, 0.0, 0.0]) @ truth[-1]
                                            for k in range(1, 5)])])
    tracker = make_tracker(TrackerConfig(), hand=hand_riding_with(palm))
    carrying = []
    for t in range(len(palm)):
        tracker._observed(t, truth[min(t, len(truth) - 1)])
        carrying.append(tracker._hand_prediction(t + 1) is not None)
    assert not carrying[0] and all(carrying[6:13])
    assert not carrying[-1]


def test_a_lift_the_track_lags_behind_is_noticed_by_the_visible_centroid():
    """A bottle raised along its axis: the dense terms cannot see the slide, so its tracked pose stays put while
    the palm lifts it 2 cm a frame; the visible object's centroid rises with the palm, and that shows the carry."""
    truth = curved_motion(7)
    tracker = make_tracker(TrackerConfig(), hand=hand_riding_with(truth))
    for t in range(7):
        tracker._observed(t, truth[0], centroid=truth[t, :3, 3] + [0.0, 0.01, 0.0])
    assert tracker._hand_prediction(6) is not None
    lagging = make_tracker(TrackerConfig(), hand=hand_riding_with(truth))
    for t in range(7):
        lagging._observed(t, truth[0])
    assert lagging._hand_prediction(6) is None


def test_candidates_prefer_the_fit_then_the_residual_then_the_features_then_the_smallest_motion():
    from egoaero.object.tracker import _Candidate

    def cand(inliers: float, features: bool, motion: float, residual: float = 1.0) -> _Candidate:
        return _Candidate([], None, residual, inliers, features, motion)  # type: ignore[arg-type]

    assert cand(0.95, False, 50.0).beats(cand(0.80, True, 0.0), tie=0.03, tie_residual=1.25)
    assert cand(0.90, True, 50.0).beats(cand(0.92, False, 0.0), tie=0.03, tie_residual=1.25)
    assert cand(0.90, False, 1.0).beats(cand(0.91, False, 5.0), tie=0.03, tie_residual=1.25)
    assert not cand(0.90, False, 5.0).beats(cand(0.91, False, 1.0), tie=0.03, tie_residual=1.25)
    # equally many inliers, one fit clearly tighter: it wins over the features and the prior
    assert cand(0.99, False, 30.0, residual=1.2).beats(cand(1.0, True, 0.0, residual=1.8), tie=0.03,
                                                        tie_residual=1.25)
    assert cand(0.99, False, 1.0, residual=1.2).beats(cand(1.0, False, 5.0, residual=1.4), tie=0.03,
                                                       tie_residual=1.25)
    assert not cand(0.99, False, 5.0, residual=1.2).beats(cand(1.0, False, 1.0, residual=1.4), tie=0.03,
                                                           tie_residual=1.25)
    # Equal fits while a palm carries the object: the one the palm turned it to wins over a tighter residual;
    # more inliers still win.
    def carried(inliers: float, residual: float, palm: bool) -> _Candidate:
        return _Candidate([], None, residual, inliers, 0, 1.0, palm)  # type: ignore[arg-type]

    assert carried(0.99, 1.4, True).beats(carried(0.98, 1.0, False), tie=0.03, tie_residual=1.25)
    assert not carried(0.99, 1.0, False).beats(carried(0.98, 1.4, True), tie=0.03, tie_residual=1.25)
    assert carried(0.99, 1.0, False).beats(carried(0.95, 1.4, True), tie=0.03, tie_residual=1.25)
    # Beyond the jump gate a fit must be clearly better: more inliers by more than the tie, no higher residual.
    assert cand(0.99, False, 50.0, residual=1.8).clearly_beats(cand(0.95, True, 0.0, residual=2.1), tie=0.03)
    assert not cand(0.97, False, 50.0, residual=1.8).clearly_beats(cand(0.95, True, 0.0, residual=2.1), tie=0.03)
    assert not cand(0.99, False, 50.0, residual=2.2).clearly_beats(cand(0.95, True, 0.0, residual=2.1), tie=0.03)


def test_inliers_are_judged_by_the_field_where_it_knows_enough_points():
    from egoaero.object.pose_graph import GraphSolution

    tracker = MemoryPoolTracker(TrackerConfig())
    gates = tracker.cfg.gates

    def solution(known: float) -> GraphSolution:
        return GraphSolution(np.eye(4)[None], 1, 0.0, 1.0, geo_support=0.2, field_known=known, field_inliers=0.95)

    # the field knows a quarter of the points: judged by it
    assert tracker._inlier_ratio(solution(gates.min_field_known), 600) == 0.95
    # a thin object's new view: a fifth of 300 points is 60 known points, enough to judge by
    assert tracker._inlier_ratio(solution(0.2), 300) == 0.95
    # too few known points: only what the memory frames' depth confirms counts
    assert tracker._inlier_ratio(solution(0.1), 300) == 0.2


def test_reacquisition_shifts_the_palm_prediction_along_each_camera_axis():
    from egoaero.object.tracker import _shifted

    pose = se3.make_pose(so3.exp(np.array([0.1, -0.2, 0.3])), np.array([0.05, -0.02, 0.6]))
    shifted = _shifted(pose, 15.0)
    offsets = np.stack([T[:3, 3] - pose[:3, 3] for T in shifted]) * 1e3
    assert len(shifted) == 6
    np.testing.assert_allclose(np.sort(np.abs(offsets).sum(axis=1)), np.full(6, 15.0))
    np.testing.assert_allclose(offsets.sum(axis=0), 0.0, atol=1e-9)
    assert all(np.allclose(T[:3, :3], pose[:3, :3]) for T in shifted)


def test_relocalization_hypotheses_find_a_turn_the_field_recognises(easy, poses):
    """Without features or a hand, the last pose turned by a tried angle about a camera axis: when the object
    really turned by 90 degrees about the optical axis, the field ranks that hypothesis first among the turns; the
    unturned pose is always tried before them."""
    observations, tracker, results = easy
    t = 12
    est = results[t].pose
    c = observations[t].centroid()
    R = so3.exp(np.radians(90.0) * np.array([0.0, 0.0, 1.0]))
    stale = se3.make_pose(R, c - R @ c) @ est  # where the object would be had it not turned back
    hyps = tracker._turned_hypotheses(observations[t], stale)
    assert len(hyps) == 1 + TrackerConfig().gates.reloc_hypotheses
    assert hyps[0] is stale
    rot, trans = pose_errors(hyps[1], poses[t], results[0].pose, poses[0])
    assert rot < 2.0 and trans < 3.0, f"{rot:.2f} deg, {trans:.2f} mm"
    assert tracker._turned_hypotheses(observations[t], None) == []


def test_relocalization_hypotheses_turn_about_the_table_normal(poses):
    """An object pushed round on a table while hidden turns about the table's normal, which for a head looking
    down at the table is no camera axis: with the normal, the tracker's hypotheses contain that turn."""
    observations = [textured_observation(T, t) for t, T in enumerate(poses[:13])]
    up = np.array([0.0, -0.8, -0.6])  # a table seen from above at 37 deg, camera frame (a still head: world)
    tracker = make_tracker(TrackerConfig(), table_normal=up)
    results = track(tracker, observations)
    t = 12
    est = results[t].pose
    c = observations[t].centroid()
    R = so3.exp(np.radians(-135.0) * up)
    stale = se3.make_pose(R, c - R @ c) @ est  # where the object would be had it not turned back
    hyps = tracker._turned_hypotheses(observations[t], stale)
    errors = [pose_errors(T, poses[t], results[0].pose, poses[0]) for T in hyps[1:]]
    assert min(rot for rot, _ in errors) < 2.0, errors
    plain = make_tracker(TrackerConfig())
    track(plain, observations)
    errors = [pose_errors(T, poses[t], results[0].pose, poses[0]) for T in plain._turned_hypotheses(
        observations[t], stale)]
    assert min(rot for rot, _ in errors) > 20.0, errors


def test_a_palm_prediction_is_placed_where_the_field_fits_the_frame(easy, poses):
    """Back from a loss on the palm's prediction, right in rotation but 4 cm off (a lever arm's worth of hand
    estimator error, beyond the dense terms' basin): the translation search puts it back within a few mm."""
    observations, tracker, results = easy
    t = 12
    est = results[t].pose
    off = se3.make_pose(est[:3, :3], est[:3, 3] + np.array([0.025, -0.02, 0.025]))
    (placed,) = tracker._placed(observations[t], [off])
    np.testing.assert_allclose(placed[:3, :3], est[:3, :3])
    rot, trans = pose_errors(placed, poses[t], results[0].pose, poses[0])
    assert trans < 4.0, f"{trans:.2f} mm (start {1e3 * np.linalg.norm(off[:3, 3] - est[:3, 3]):.0f} mm off)"



def without_feature_consensus(tracker: MemoryPoolTracker) -> None:
    """From now on the tracker's matches form no RANSAC consensus (an unseen face, a textureless view)."""
    from egoaero.object.coarse import CoarseEstimate

    coarse = tracker._coarse

    def no_consensus(obs, feats, predicted, relocalizing):
        est, refs = coarse(obs, feats, predicted, relocalizing)
        return CoarseEstimate(None, 0, est.matches), refs

    tracker._coarse = no_consensus


def test_a_relocalization_without_features_places_a_last_pose_that_was_off(poses):
    """The last pose before a loss was 3 cm off (a smooth surface slid along itself), and back from the loss no
    feature consensus forms: the last pose moved by the centroid's shift keeps that offset, the one placed where
    the field fits the frame does not."""
    tracker = make_tracker(TrackerConfig())
    observations = [textured_observation(T, t, empty_mask=t in HIDDEN) for t, T in enumerate(poses)]
    results = track(tracker, observations[:10])
    frame, pose = tracker.motion.last
    off = se3.make_pose(pose[:3, :3], pose[:3, 3] + np.array([0.03, 0.0, 0.0]))
    tracker.motion.last, tracker.prev = (frame, off), tracker.prev._replace(pose=off)
    tracker.history[-1] = (frame, off)
    track(tracker, observations[10:15])
    without_feature_consensus(tracker)
    r = tracker.track(observations[15])
    assert r.status == TrackStatus.RELOCALIZED
    rot, trans = pose_errors(r.pose, poses[15], results[0].pose, poses[0])
    assert rot < 4.0 and trans < 4.0, f"{rot:.2f} deg, {trans:.2f} mm"  # it turned 10 deg while hidden



def picked_up_while_hidden(poses: np.ndarray) -> tuple[np.ndarray, MemoryPoolTracker, list, list]:
    """The object moves by itself past a still palm (no carry) for 10 frames, then the palm grasps it while it is
    hidden (HIDDEN) and turns it 65 deg about a direction near the viewing ray. Returns the (16,4,4) true poses,
    the tracker after frame 14 with no feature consensus from then on, the observations and the results."""
    view = poses[9][:3, :3].T @ np.array([0.3, 0.0, 1.0]) / np.hypot(0.3, 1.0)  # object frame, near the viewing ray
    back = poses[9] @ se3.make_pose(so3.exp(np.radians(65.0) * view), np.zeros(3))
    truth = np.concatenate([poses[:10], np.stack([se3.interpolate(poses[9], back, s)
                                                  for s in np.linspace(0.2, 1.0, 6)])])
    palm = np.concatenate([np.repeat(poses[9][None], 10, axis=0), truth[10:]])
    tracker = make_tracker(TrackerConfig(), hand=hand_riding_with(palm))
    observations = [textured_observation(T, t, empty_mask=t in HIDDEN) for t, T in enumerate(truth)]
    results = track(tracker, observations[:15])
    without_feature_consensus(tracker)
    return truth, tracker, observations, results


def test_a_hand_that_picked_the_object_up_while_it_was_hidden_relocalizes_it(poses):
    """The palm stood still while the object moved by itself (no carry), then grasped the hidden object and turned
    it 65 deg: back from the loss without a feature consensus, the last pose carried by the palm's motion is
    tried and wins."""
    truth, tracker, observations, results = picked_up_while_hidden(poses)
    assert tracker.carry_ref is None
    r = tracker.track(observations[15])
    assert r.status == TrackStatus.RELOCALIZED
    rot, trans = pose_errors(r.pose, truth[15], results[0].pose, truth[0])
    assert rot < 2.0 and trans < 2.0, f"{rot:.2f} deg, {trans:.2f} mm"


def test_the_palm_prediction_is_tried_as_it_is_when_the_translation_search_slides_it_away(poses):
    """As above, but the translation search puts the palm's prediction 4 cm off (where the field knows little of
    the view the object was turned to, another surface fits more of the frame): the prediction itself, right to
    a few mm, is tried too and wins."""
    truth, tracker, observations, results = picked_up_while_hidden(poses)
    tracker._placed = lambda obs, found: [se3.make_pose(T[:3, :3], T[:3, 3] + [0.04, 0.0, 0.0]) for T in found]
    r = tracker.track(observations[15])
    assert r.status == TrackStatus.RELOCALIZED
    rot, trans = pose_errors(r.pose, truth[15], results[0].pose, truth[0])
    assert rot < 2.0 and trans < 2.0, f"{rot:.2f} deg, {trans:.2f} mm"


# -- ego-motion compensation ---------------------------------------------------------------------------------------

def walking_head(n: int) -> np.ndarray:
    """(n,4,4) camera-to-world poses of a head turning ever faster (1.5 t^2 deg) and stepping 25 mm per frame."""
    return np.stack([se3.make_pose(so3.exp(np.radians([0.5, 1.5, -0.25]) * t * t),
                                   [0.025 * t, 0.004 * t, -0.01 * t]) for t in range(n)])


def test_motion_model_predicts_in_the_world_frame():
    camera = walking_head(6)
    W0 = se3.make_pose(so3.exp([0.2, -0.4, 0.1]), [0.05, -0.02, 0.5])  # object-to-world
    still = se3.inverse(camera) @ W0                                  # object-to-camera of a still object
    model = _MotionModel(camera)
    model.update(0, still[0])
    model.update(1, still[1])
    np.testing.assert_allclose(model.predict(2), still[2], atol=1e-12)
    np.testing.assert_allclose(model.still(4), still[4], atol=1e-12)  # after a gap: where it stood
    # A camera-frame model extrapolates the head's last turn onto the object, or keeps it where the camera saw it.
    plain = _MotionModel()
    plain.update(0, still[0])
    plain.update(1, still[1])
    assert np.degrees(so3.angle((se3.inverse(plain.predict(2)) @ still[2])[:3, :3])) > 2.0
    assert np.degrees(so3.angle((se3.inverse(plain.still(4)) @ still[4])[:3, :3])) > 10.0
    # An object moving at a constant world velocity V is predicted exactly too.
    V = se3.make_pose(so3.exp([0.0, 0.0, 0.05]), [0.01, 0.0, 0.0])
    moving = se3.inverse(camera) @ np.stack([np.linalg.matrix_power(V, t) @ W0 for t in range(6)])
    model = _MotionModel(camera)
    model.update(2, moving[2])
    model.update(3, moving[3])
    np.testing.assert_allclose(model.predict(4), moving[4], atol=1e-12)


def test_a_resting_object_is_told_by_its_world_position_not_by_the_moving_camera():
    """`_at_rest`: an object still in the world seen from a walking head rests; one sliding 2 mm per frame does
    not, nor one the palm carries. Before two tracked frames nothing is known."""
    camera = walking_head(7)
    W = se3.make_pose(so3.exp([0.1, 0.3, 0.0]), [0.0, 0.0, 0.5])
    still = se3.inverse(camera) @ W
    sliding = se3.inverse(camera) @ np.stack([se3.make_pose(W[:3, :3], W[:3, 3] + [0.002 * t, 0.0, 0.0])
                                              for t in range(7)])
    tracker = make_tracker(TrackerConfig(), camera_poses=camera)
    assert not tracker._at_rest()
    for t in range(7):
        tracker._observed(t, still[t])
    assert tracker._at_rest()
    tracker.carry_ref = tracker.history[-1]
    assert not tracker._at_rest()
    tracker = make_tracker(TrackerConfig(), camera_poses=camera)
    for t in range(7):
        tracker._observed(t, sliding[t])
    assert not tracker._at_rest()


def test_gap_filling_holds_a_still_object_still_under_a_moving_head():
    camera = walking_head(7)
    W = se3.make_pose(so3.exp([0.1, 0.3, 0.0]), [0.0, 0.0, 0.5])
    still = se3.inverse(camera) @ W
    results = [observed(still[0])] + [lost() for _ in range(5)] + [observed(still[6])]
    out = fill_gaps(results, 30, camera_poses=camera)
    for t in range(1, 6):
        np.testing.assert_allclose(out[t].pose, still[t], atol=1e-9)
    plain = fill_gaps(results, 30)  # interpolated in the camera frame: the head's turn is not a screw motion
    assert max(pose_errors(plain[t].pose, still[t], still[0], still[0])[1] for t in range(1, 6)) > 5.0
