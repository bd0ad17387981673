"""The ICP baseline (`tracker.method=icp`): Jacobian, tracking accuracy on a rendered sequence, LOST/REJECTED."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import HandRect, box_and_cylinder_mesh, motion_poses, render_observation

from egoaero.geometry import se3, so3
from egoaero.object.icp import IcpConfig, IcpTracker, VoxelModel, point_to_plane_residuals
from egoaero.object.observation import ObservationConfig, canonical_pose
from egoaero.object.result import TrackStatus


@pytest.fixture(scope="module")
def sequence():
    """30 frames of the box + cylinder, 2 deg and 3 mm per frame: (poses (30,4,4) object-to-camera, observations)."""
    poses = motion_poses(30)
    mesh = box_and_cylinder_mesh()
    return poses, [render_observation(T, i, mesh=mesh) for i, T in enumerate(poses)]


def pose_errors(T_est: np.ndarray, T_gt: np.ndarray, T_est0: np.ndarray, T_gt0: np.ndarray) -> tuple[float, float]:
    """Rotation (deg) and translation (mm) error of an estimated object(canonical)-to-camera pose.

    The canonical frame is the tracker's own (fixed offset C from the true object frame), so the truth for the
    estimate is ``T_gt C`` with ``C = T_gt0^-1 T_est0`` from frame 0. Comparing there, rather than the camera-frame
    motions ``T_t T_0^-1``, measures the translation at the canonical origin (on the object), where a rotation
    error is not multiplied by the 0.4 m lever to the camera centre.
    """
    expected = T_gt @ se3.inverse(T_gt0) @ T_est0
    E = se3.inverse(expected) @ T_est
    return float(np.rad2deg(so3.angle(E[:3, :3]))), float(1e3 * np.linalg.norm(E[:3, 3]))


def test_point_to_plane_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    T = se3.make_pose(so3.random_rotation(rng), rng.normal(0.0, 0.1, 3) + [0.0, 0.0, 0.5])
    p = rng.normal(0.0, 0.05, (20, 3)) + [0.0, 0.0, 0.5]
    m = rng.normal(0.0, 0.05, (20, 3))
    n = rng.normal(size=(20, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)

    def residual(dxi: np.ndarray) -> np.ndarray:
        # Straight from the definition r = n^T (T'^-1 p - m) with T' = exp(dxi^) T.
        q = se3.transform_points(se3.inverse(se3.apply_update(T, dxi)), p)
        return np.einsum("ij,ij->i", n, q - m)

    r, J = point_to_plane_residuals(T, p, m, n)
    np.testing.assert_allclose(r, residual(np.zeros(6)), atol=1e-12)
    h = 1e-6
    J_num = np.stack([(residual(h * e) - residual(-h * e)) / (2 * h) for e in np.eye(6)], axis=1)
    np.testing.assert_allclose(J, J_num, atol=1e-7, rtol=1e-6)


def test_tracks_thirty_frames_within_two_degrees_and_three_millimetres(sequence):
    poses, observations = sequence
    tracker = IcpTracker(IcpConfig())
    results = [tracker.track(o) for o in observations]
    assert results[0].status == TrackStatus.INITIALIZED
    np.testing.assert_allclose(results[0].pose, canonical_pose(observations[0]))
    assert all(r.status == TrackStatus.TRACKED for r in results[1:])
    for t, r in enumerate(results):
        rot, trans = pose_errors(r.pose, poses[t], results[0].pose, poses[0])
        assert rot < 2.0 and trans < 3.0, f"frame {t}: {rot:.2f} deg, {trans:.2f} mm"
        assert 0.3 <= r.inlier_ratio <= 1.0 and r.confidence == r.inlier_ratio and r.matches == 0
        assert np.isfinite(r.residual_mm) and r.residual_mm < 1.0  # exact depth: sub-millimetre residual
    assert 0 < tracker.model.size <= IcpConfig().max_model_points


def test_empty_frame_is_lost_and_tracking_resumes_from_the_last_pose(sequence):
    poses, observations = sequence
    tracker = IcpTracker(IcpConfig())
    assert tracker.track(render_observation(poses[0], 0, empty_mask=True)).status == TrackStatus.LOST
    results = {t: tracker.track(observations[t]) for t in range(1, 10)}
    assert results[1].status == TrackStatus.INITIALIZED  # the first usable frame defines the canonical frame
    before = tracker.pose
    lost = tracker.track(render_observation(poses[10], 10, empty_mask=True))
    assert lost.status == TrackStatus.LOST and lost.pose is None and lost.confidence == 0.0
    np.testing.assert_array_equal(tracker.pose, before)  # state kept
    # Back after one hidden frame: two frames of motion from the last pose, zero velocity, still in the basin.
    for t in range(11, 16):
        r = tracker.track(observations[t])
        assert r.status == TrackStatus.TRACKED
        rot, trans = pose_errors(r.pose, poses[t], results[1].pose, poses[1])
        assert rot < 2.0 and trans < 3.0


def test_tiny_observation_is_lost(sequence):
    poses, observations = sequence
    tracker = IcpTracker(IcpConfig(min_points=50))
    tiny = render_observation(poses[0], 0, cfg=ObservationConfig(sample_points=20))
    assert tiny.sample.size == 20
    assert tracker.track(tiny).status == TrackStatus.LOST
    assert not tracker.initialized


def test_unmatched_frame_is_rejected_without_moving_the_pose(sequence):
    poses, observations = sequence
    tracker = IcpTracker(IcpConfig())
    tracker.track(observations[0])
    tracker.track(observations[1])
    before = tracker.pose
    # The object jumps 10 cm away: nothing lies within max_correspondence of the model.
    far = poses[2].copy()
    far[:3, 3] += [0.10, 0.0, 0.0]
    r = tracker.track(render_observation(far, 2))
    assert r.status == TrackStatus.REJECTED and r.pose is None
    assert r.inlier_ratio < IcpConfig().min_inlier_ratio and r.confidence == 0.0
    np.testing.assert_array_equal(tracker.pose, before)


def test_the_normal_gate_tracks_noisy_depth_through_a_partly_occluding_hand():
    """The KinectFusion-style option (a 30 deg normal gate): the plain peer's default, without it, lets the model's
    border at the hand pull on the frame (4.7 deg here)."""
    poses = motion_poses(15)
    hand = HandRect(213, 258, 245, 330)  # covers a band across the object's middle in the first frames
    observations = [render_observation(T, i, hand=hand if i % 3 == 0 else None, depth_noise=0.001, seed=5)
                    for i, T in enumerate(poses)]
    assert observations[0].hand_occlusion > 0.1
    tracker = IcpTracker(IcpConfig(max_normal_angle=30.0))
    results = [tracker.track(o) for o in observations]
    assert all(r.status.observed for r in results)
    for t, r in enumerate(results):
        rot, trans = pose_errors(r.pose, poses[t], results[0].pose, poses[0])
        assert rot < 2.0 and trans < 3.0, f"frame {t}: {rot:.2f} deg, {trans:.2f} mm"


def test_model_memory_is_bounded(sequence):
    _, observations = sequence
    tracker = IcpTracker(IcpConfig(max_model_points=300))
    for o in observations[:5]:
        tracker.track(o)
    assert tracker.model.size == 300


def test_voxel_model_keeps_the_first_point_per_voxel():
    model = VoxelModel(voxel=0.01, capacity=10)
    n = np.tile([0.0, 0.0, -1.0], (3, 1))
    assert model.add(np.array([[0.001, 0.001, 0.0], [0.002, 0.002, 0.0], [0.015, 0.0, 0.0]]), n) == 2
    assert model.add(np.array([[0.009, 0.009, 0.009], [-0.001, 0.0, 0.0]]), n[:2]) == 1  # first voxel taken
    np.testing.assert_allclose(model.points, [[0.001, 0.001, 0.0], [0.015, 0.0, 0.0], [-0.001, 0.0, 0.0]])


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="kernel"):
        IcpConfig(kernel="nope")
    with pytest.raises(ValueError, match="max_correspondence"):
        IcpConfig(max_correspondence=0.0)
    with pytest.raises(ValueError, match="min_inlier_ratio"):
        IcpConfig(min_inlier_ratio=1.5)


def test_pca_normals_fit_the_accumulated_points_and_keep_the_given_orientation():
    from scipy.spatial import cKDTree

    from egoaero.object.icp import pca_normals

    rng = np.random.default_rng(0)
    sphere = rng.normal(size=(2000, 3))
    sphere = 0.05 * sphere / np.linalg.norm(sphere, axis=1, keepdims=True)
    radial = sphere / 0.05
    # Orientation hints off by up to ~40 deg (as a single view's normals are): the fit replaces them, keeps their side.
    hints = radial + rng.normal(0, 0.3, radial.shape)
    hints /= np.linalg.norm(hints, axis=1, keepdims=True)
    inward = -hints
    normals = pca_normals(sphere, cKDTree(sphere), 0.01, inward)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
    cos = np.abs(np.einsum("na,na->n", normals, radial))
    assert np.median(cos) > 0.995 and cos.min() > 0.95  # radial ...
    assert (np.einsum("na,na->n", normals, inward) > 0).all()  # ... on the hints' side
    assert np.median(np.abs(np.einsum("na,na->n", hints, radial))) < 0.97  # (which were not radial)
    # A point with too few neighbours in reach keeps its hint.
    lone = np.vstack([sphere, [[1.0, 1.0, 1.0]]])
    hint = np.vstack([inward, [[0.0, 0.0, 1.0]]])
    np.testing.assert_array_equal(pca_normals(lone, cKDTree(lone), 0.01, hint)[-1], [0.0, 0.0, 1.0])
