import numpy as np
import trimesh

from egoaero.contact.gaps import batched_signed_distances, finger_gaps, region_gaps
from egoaero.geometry import se3
from egoaero.geometry.surface import SurfaceSamples
from egoaero.hand.skeleton import FINGER_PAD_REGION, FINGERS


def test_region_gaps_average_the_nearest_vertices_in_the_moving_object_frame():
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    surface = SurfaceSamples.from_mesh(box, 20000, np.random.default_rng(0))
    pose = se3.make_pose(np.eye(3), np.array([0.3, 0.0, 0.05]))
    # three vertices 5 mm above the top face, one 2 mm inside it
    verts = np.array([[0.3, 0.0, 0.105], [0.31, 0.0, 0.105], [0.29, 0.01, 0.105], [0.3, 0.0, 0.098]])[None]
    gaps = region_gaps(verts, np.array([True]), pose[None], np.array([True]), surface,
                       [np.array([0, 1, 2]), np.array([3]), np.array([], int), np.array([0, 1, 2, 3])], 0.5)
    np.testing.assert_allclose(gaps[0, :2], [0.005, -0.002], atol=1e-3)
    np.testing.assert_allclose(gaps[0, 3], (0.005 - 0.002) / 2, atol=1e-3)  # the nearer half: one above, one inside
    assert np.isnan(gaps[0, 2])
    assert np.isnan(region_gaps(verts, np.array([False]), pose[None], np.array([True]), surface,
                                [np.array([0])], 0.1)).all()


def test_finger_gaps_follow_the_pad_labels():
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    surface = SurfaceSamples.from_mesh(box, 20000, np.random.default_rng(0))
    label = np.array([int(FINGER_PAD_REGION[f]) for f in FINGERS])
    verts = np.array([[0.0, 0.0, 0.05 + 0.001 * (k + 1)] for k in range(5)])[None]
    gaps = finger_gaps(verts, np.array([True]), label, np.eye(4)[None], np.array([True]), surface, 0.1)
    np.testing.assert_allclose(gaps[0], 0.001 * np.arange(1, 6), atol=5e-4)


def test_batched_signed_distances_leave_non_finite_points_unresolved():
    """A simulation that blew up hands in NaN keypoints: they are unresolved (+inf, zero normal), not an error."""
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    surface = SurfaceSamples.from_mesh(box, 20000, np.random.default_rng(0))
    points = np.array([[[0.0, 0.0, 0.06], [np.nan, 0.0, 0.0], [0.0, 0.0, 0.045]]])
    s, n = batched_signed_distances(points, np.eye(4)[None], surface, 0.02)
    np.testing.assert_allclose(s[0, [0, 2]], [0.01, -0.005], atol=1e-3)
    assert s[0, 1] == np.inf and not n[0, 1].any()
    np.testing.assert_allclose(n[0, 0], [0.0, 0.0, 1.0], atol=1e-6)


def test_batched_signed_distances_skip_points_out_of_reach_with_the_same_result():
    """Points beyond max_distance of the samples' bounding ball are not queried; in reach or not, the distances are
    those of a query of every point."""
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    surface = SurfaceSamples.from_mesh(box, 5000, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    points = rng.uniform(-0.25, 0.25, (3, 40, 3))
    poses = np.stack([se3.make_pose(np.eye(3), np.array([0.02 * k, 0.0, 0.0])) for k in range(3)])
    s, n = batched_signed_distances(points, poses, surface, 0.03)
    local = points - poses[:, None, :3, 3]
    d, i = surface.tree.query(local.reshape(-1, 3), distance_upper_bound=0.03)
    far = ~np.isfinite(d.reshape(3, 40))
    assert far.any() and (~far).any()
    assert np.all(np.isinf(s[far])) and not n[far].any()
    expected = np.einsum("ij,ij->i", local.reshape(-1, 3)[~far.ravel()] - surface.points[i[~far.ravel()]],
                         surface.normals[i[~far.ravel()]])
    np.testing.assert_allclose(s[~far], expected, atol=1e-12)
