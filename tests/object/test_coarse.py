"""Coarse pose initialisation: 3-point RANSAC on 3D-3D correspondences, the 2D feature matcher on rendered views,
and the batched Kabsch behind the RANSAC hypotheses.

conftest's render_observation paints every frame with fresh RGB noise (no texture moves with the object), so
feature tests render through `textured_observation` here: the colour of a pixel is a fixed 3D value-noise texture
evaluated at the object-frame point it sees, i.e. the same surface looks the same from every view.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import HEIGHT, K_DEFAULT, WIDTH, HandRect, box_and_cylinder_mesh, motion_poses, render_depth, \
    render_observation
from scipy.ndimage import map_coordinates

from egoaero.geometry import se3, so3
from egoaero.geometry.align import kabsch, kabsch_batched
from egoaero.object.coarse import CoarseConfig, FeatureMatcher, FrameFeatures, ransac_pose
from egoaero.object.observation import ObjectObservation, ObservationConfig, observe

# -- a surface texture that moves with the object ------------------------------------------------------------------

_TEXTURE_CELL = 0.0025   # metres between value-noise lattice nodes (~4 px at 0.4 m): blobs SIFT and ORB can use
_TEXTURE_ORIGIN = -0.07  # lattice corner, object frame, metres; 60 cells cover the test objects
_TEXTURE = np.random.default_rng(1234).uniform(0.0, 255.0, (60, 60, 60))


def surface_texture(x: np.ndarray) -> np.ndarray:
    """(N,) grey value 0-255 of object-frame points x (N,3), metres (trilinear value noise)."""
    g = (np.asarray(x, float) - _TEXTURE_ORIGIN) / _TEXTURE_CELL
    return map_coordinates(_TEXTURE, g.T, order=1, mode="nearest")


def textured_observation(T_obj_to_cam: np.ndarray, index: int, mesh: trimesh.Trimesh | None = None,
                         hand: HandRect | None = None, empty_mask: bool = False,
                         cfg: ObservationConfig | None = None) -> ObjectObservation:
    """Like conftest.render_observation, but the object carries a texture fixed to its surface (background grey).

    Args:
        T_obj_to_cam: (4,4) object-to-camera pose, metres.
        index: frame index.
        hand: optional rectangular occluder 3 cm in front of the object (hand mask, hides the object).
        empty_mask: give an all-false object mask.
    """
    mesh = box_and_cylinder_mesh() if mesh is None else mesh
    depth, obj = render_depth(mesh, T_obj_to_cam, K_DEFAULT, (WIDTH, HEIGHT))
    v, u = np.nonzero(obj)
    rays = np.stack([u, v, np.ones_like(u)], axis=1).astype(float) @ np.linalg.inv(K_DEFAULT).T
    x = se3.transform_points(se3.inverse(T_obj_to_cam), rays * depth[v, u, None].astype(float))
    rgb = np.full((HEIGHT, WIDTH, 3), 128, np.uint8)
    rgb[v, u] = np.clip(surface_texture(x), 0, 255).astype(np.uint8)[:, None]
    hand_mask = None
    if hand is not None:
        hand_mask = np.zeros((HEIGHT, WIDTH), bool)
        hand_mask[hand.r0:hand.r1, hand.c0:hand.c1] = True
        depth = depth.copy()
        depth[hand_mask] = depth[obj].min() - 0.03
        obj = obj & ~hand_mask
    mask = np.zeros_like(obj) if empty_mask else obj
    return observe(index, rgb, depth, K_DEFAULT, mask, hand_mask, cfg or ObservationConfig())


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(degrees, millimetres) between two poses."""
    return (float(np.degrees(so3.geodesic_distance(T_est[:3, :3], T_true[:3, :3]))),
            float(1e3 * np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])))


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rotate_about_random_perpendicular(n: np.ndarray, deg: float, rng: np.random.Generator) -> np.ndarray:
    """(N,3) unit vectors at exactly `deg` degrees from the unit vectors n (N,3)."""
    axis = unit(np.cross(n, rng.normal(size=n.shape)))
    return np.einsum("nij,nj->ni", so3.exp(axis * np.radians(deg)), n)


@pytest.fixture
def correspondences():
    """120 inliers (1 mm noise per axis) + 80 gross outliers: (T_true, camera points, camera normals, object
    points, object normals, inlier mask)."""
    rng = np.random.default_rng(11)
    T = se3.make_pose(so3.random_rotation(rng), np.array([0.03, -0.02, 0.45]))
    n_in, n_out = 120, 80
    x = rng.uniform(-0.05, 0.05, (n_in + n_out, 3))
    nx = unit(rng.normal(size=(n_in + n_out, 3)))
    p = se3.transform_points(T, x) + rng.normal(0.0, 0.001, x.shape)
    n_cam = nx @ T[:3, :3].T
    # Outliers: points elsewhere on the object (wrong matches), with normals of their own.
    p[n_in:] = se3.transform_points(T, rng.uniform(-0.05, 0.05, (n_out, 3)))
    n_cam[n_in:] = unit(rng.normal(size=(n_out, 3)))
    inlier = np.arange(n_in + n_out) < n_in
    order = rng.permutation(n_in + n_out)
    return T, p[order], n_cam[order], x[order], nx[order], inlier[order]


# -- ransac_pose ---------------------------------------------------------------------------------------------------

def test_ransac_recovers_the_pose_through_forty_percent_outliers(correspondences):
    T, p, n_cam, x, nx, inlier = correspondences
    est = ransac_pose(p, n_cam, x, nx, CoarseConfig(), np.random.default_rng(0))
    assert est.pose is not None
    rot, trans = pose_error(est.pose, T)
    assert rot < 0.5 and trans < 1.0, f"{rot:.3f} deg, {trans:.3f} mm"
    assert est.matches == 200
    # 1 mm per-axis noise stays inside the 5 mm gate; an outlier lands within 5 mm (and 30 deg) only by chance.
    assert 115 <= est.inliers <= 123, est.inliers
    np.testing.assert_allclose(est.pose[3], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(est.pose[:3, :3] @ est.pose[:3, :3].T, np.eye(3), atol=1e-12)


def test_ransac_is_deterministic_for_a_seed(correspondences):
    _, p, n_cam, x, nx, _ = correspondences
    a = ransac_pose(p, n_cam, x, nx, CoarseConfig(), np.random.default_rng(5))
    b = ransac_pose(p, n_cam, x, nx, CoarseConfig(), np.random.default_rng(5))
    np.testing.assert_array_equal(a.pose, b.pose)
    assert a.inliers == b.inliers


def test_ransac_without_enough_correspondences_gives_no_pose(correspondences):
    T, p, n_cam, x, nx, inlier = correspondences
    keep = np.flatnonzero(inlier)[:7]  # perfect correspondences, but fewer than min_inliers (8)
    est = ransac_pose(p[keep], n_cam[keep], x[keep], nx[keep], CoarseConfig(), np.random.default_rng(0))
    assert est.pose is None and est.inliers == 0 and est.matches == 7
    # Enough of them, but all outliers: no hypothesis gathers 8 supporters.
    out = np.flatnonzero(~inlier)[:40]
    est = ransac_pose(p[out], n_cam[out], x[out], nx[out], CoarseConfig(), np.random.default_rng(0))
    assert est.pose is None and est.inliers < 8 and est.matches == 40


def test_ransac_judges_the_inlier_share_per_reference_frame(correspondences):
    """30 good matches to the previous frame, 170 wrong ones to memory frames of other views: pooled, 15% agree
    (below min_inlier_fraction 0.25) and the consensus would be thrown away; per reference it is clear."""
    T, p, n_cam, x, nx, inlier = correspondences
    rng = np.random.default_rng(3)
    good = np.flatnonzero(inlier)[:30]
    wrong = np.arange(170)
    xw = rng.uniform(-0.05, 0.05, (170, 3))
    pw = se3.transform_points(T, rng.uniform(-0.05, 0.05, (170, 3)))
    nw = unit(rng.normal(size=(170, 3)))
    P = np.concatenate([p[good], pw])
    N = np.concatenate([n_cam[good], nw])
    X = np.concatenate([x[good], xw])
    NX = np.concatenate([nx[good], nw @ T[:3, :3]])
    cfg = CoarseConfig()
    assert ransac_pose(P, N, X, NX, cfg, np.random.default_rng(0)).pose is None  # pooled
    groups = np.concatenate([np.zeros(30, np.int64), 1 + wrong % 4])
    est = ransac_pose(P, N, X, NX, cfg, np.random.default_rng(0), groups)
    assert est.pose is not None and pose_error(est.pose, T)[1] < 1.5
    # Supporters may be spread over references: 3 + 3 + 3 agreeing matches of 4 each pass min_inliers 8 together.
    few = np.concatenate([good[:9], np.flatnonzero(~inlier)[:3]])
    spread = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 0, 1, 2])
    assert ransac_pose(p[few], n_cam[few], x[few], nx[few], cfg, np.random.default_rng(0), spread).pose is not None
    # ... but a reference where most matches disagree lends no support.
    lone = np.concatenate([good[:8], np.flatnonzero(~inlier)[:40]])
    one_group = np.zeros(48, np.int64)
    assert ransac_pose(p[lone], n_cam[lone], x[lone], nx[lone], cfg, np.random.default_rng(0), one_group).pose is None


def test_ransac_normal_check_rejects_disagreeing_normals():
    rng = np.random.default_rng(2)
    T = se3.make_pose(so3.random_rotation(rng), np.array([0.0, 0.0, 0.4]))
    x = rng.uniform(-0.05, 0.05, (100, 3))
    nx = unit(rng.normal(size=(100, 3)))
    p = se3.transform_points(T, x)  # exact positions everywhere
    n_cam = nx @ T[:3, :3].T
    bad = np.arange(100) >= 70
    cfg = CoarseConfig()  # normal_deg 30
    # 45 deg off: positions agree but the surfaces do not, so these 30 are not inliers.
    n45 = n_cam.copy()
    n45[bad] = rotate_about_random_perpendicular(n_cam[bad], 45.0, rng)
    est = ransac_pose(p, n45, x, nx, cfg, np.random.default_rng(0))
    assert est.inliers == 70
    rot, trans = pose_error(est.pose, T)
    assert rot < 1e-6 and trans < 1e-6
    # 20 deg off is within the 30 deg tolerance: all 100 count.
    n20 = n_cam.copy()
    n20[bad] = rotate_about_random_perpendicular(n_cam[bad], 20.0, rng)
    assert ransac_pose(p, n20, x, nx, cfg, np.random.default_rng(0)).inliers == 100
    # Every normal flipped: no correspondence survives, so no pose despite exact positions.
    est = ransac_pose(p, -n_cam, x, nx, cfg, np.random.default_rng(0))
    assert est.pose is None and est.inliers == 0


# -- FeatureMatcher on rendered views ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def two_views():
    """Poses 6 deg and 9 mm apart (frames 0 and 3 of motion_poses)."""
    return motion_poses(4)[[0, 3]]


def lifted_errors(matcher: FeatureMatcher, poses: np.ndarray, render) -> tuple[np.ndarray, FrameFeatures,
                                                                                FrameFeatures]:
    """Match two rendered views; return (P,) 3D distances (m) between the first view's matched points moved by
    the true relative pose and the second view's, and both views' features."""
    a = matcher.extract(render(poses[0], 0))
    b = matcher.extract(render(poses[1], 3))
    idx = matcher.match(a, b)
    rel = poses[1] @ se3.inverse(poses[0])  # camera 0 -> camera 1
    d = np.linalg.norm(se3.transform_points(rel, a.points[idx[:, 0]]) - b.points[idx[:, 1]], axis=1)
    return d, a, b


@pytest.mark.parametrize("features", ["sift", "orb"])
def test_feature_matches_agree_with_the_true_relative_pose(two_views, features):
    matcher = FeatureMatcher(CoarseConfig(features=features))
    obs = textured_observation(two_views[0], 0)
    feats = matcher.extract(obs)
    assert matcher.extract(obs) is feats  # cached on the observation
    assert 100 <= len(feats) <= CoarseConfig().max_features
    # Keypoints are lifted from valid object pixels: on the object surface, with unit normals facing the camera.
    assert np.all(feats.points[:, 2] > 0.3) and np.all(feats.points[:, 2] < 0.5)
    np.testing.assert_allclose(np.linalg.norm(feats.normals, axis=1), 1.0, atol=1e-5)
    assert np.all(np.einsum("ij,ij->i", feats.normals, feats.points) < 0)
    d, a, b = lifted_errors(matcher, two_views, textured_observation)
    assert len(d) >= 80, len(d)
    assert np.mean(d < 0.003) >= 0.9, f"{np.mean(d < 0.003):.2f} of {len(d)} matches within 3 mm"
    assert np.median(d) < 0.0015
    idx = matcher.match(a, b)
    assert len(np.unique(idx[:, 1])) == len(idx)  # mutual check: one query per train feature
    # The lifted matches feed RANSAC straight to the true pose (view 0's camera frame is the "object" frame here).
    x, nx = a.in_object_frame(np.eye(4))
    est = ransac_pose(b.points[idx[:, 1]], b.normals[idx[:, 1]], x[idx[:, 0]], nx[idx[:, 0]],
                      CoarseConfig(), np.random.default_rng(0))
    rot, trans = pose_error(est.pose, two_views[1] @ se3.inverse(two_views[0]))
    assert rot < 0.5 and trans < 1.0


def test_untextured_noise_gives_no_consistent_matches(two_views):
    """Control for the test above: conftest's per-frame RGB noise has nothing to match across views."""
    d, _, _ = lifted_errors(FeatureMatcher(CoarseConfig()), two_views, render_observation)
    assert np.sum(d < 0.003) < 5


def test_empty_observation_has_no_features_and_no_matches(two_views):
    matcher = FeatureMatcher(CoarseConfig())
    empty = matcher.extract(textured_observation(two_views[0], 0, empty_mask=True))
    full = matcher.extract(textured_observation(two_views[0], 0))
    assert len(empty) == 0
    assert matcher.match(empty, full).shape == (0, 2)
    assert matcher.match(full, empty).shape == (0, 2)


def test_unknown_feature_type_is_refused():
    with pytest.raises(ValueError, match="sift or orb"):
        FeatureMatcher(CoarseConfig(features="surf"))


# -- kabsch_batched ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [3, 4, 7])
def test_kabsch_batched_equals_kabsch_per_problem(n):
    rng = np.random.default_rng(n)
    B = 64
    R_true = so3.random_rotation(rng, (B,))
    P = rng.normal(0.0, 0.05, (B, n, 3))
    Q = np.einsum("bij,bnj->bni", R_true, P) + rng.normal(0.0, 0.2, (B, 1, 3)) + rng.normal(0.0, 1e-6, (B, n, 3))
    Q[::4] = rng.normal(0.0, 0.05, (B // 4, n, 3))  # unrelated sets: the best orthogonal map is often a reflection
    R, t = kabsch_batched(P, Q)
    assert R.shape == (B, 3, 3) and t.shape == (B, 3)
    for b in range(B):
        R1, t1 = kabsch(P[b], Q[b])
        np.testing.assert_allclose(R[b], R1, atol=1e-9)
        np.testing.assert_allclose(t[b], t1, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    # The related (noise 1 um) problems are solved: their rotations are the true ones.
    related = np.ones(B, bool)
    related[::4] = False
    assert np.degrees(so3.geodesic_distance(R[related], R_true[related])).max() < 0.01
