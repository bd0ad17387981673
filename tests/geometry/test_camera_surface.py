import numpy as np
import pytest
import trimesh

from egoaero.geometry import camera
from egoaero.geometry.surface import MeshProximity, SurfaceSamples

K = np.array([[500.0, 0.0, 320.0], [0.0, 480.0, 240.0], [0.0, 0.0, 1.0]])


def test_project_known_point():
    uv, z = camera.project(np.array([[0.1, -0.05, 2.0], [0.0, 0.0, -1.0]]), K)
    np.testing.assert_allclose(uv[0], [320.0 + 500.0 * 0.05, 240.0 - 480.0 * 0.025])
    assert z.tolist() == [2.0, -1.0]
    assert np.all(np.isnan(uv[1]))


def test_backproject_inverts_project():
    rng = np.random.default_rng(0)
    H, W = 48, 64
    depth = rng.uniform(0.5, 3.0, (H, W))
    depth[5, 7] = 0.0
    depth[6, 8] = np.nan
    mask = np.ones((H, W), dtype=bool)
    mask[0, :] = False
    points, pix = camera.backproject(depth, K, mask)
    assert points.shape[0] == H * W - W - 2
    assert not np.any((pix[:, 0] == 5) & (pix[:, 1] == 7))
    uv, z = camera.project(points, K)
    np.testing.assert_allclose(uv[:, 0], pix[:, 1], atol=1e-9)
    np.testing.assert_allclose(uv[:, 1], pix[:, 0], atol=1e-9)
    np.testing.assert_allclose(z, depth[pix[:, 0], pix[:, 1]])
    pm = camera.point_map(depth, K)
    np.testing.assert_allclose(pm[pix[:, 0], pix[:, 1]], points, atol=1e-12)
    assert np.all(pm[5, 7] == 0.0) and np.all(pm[6, 8] == 0.0)


def test_normals_of_planes():
    H, W = 30, 40
    depth = np.full((H, W), 1.5)
    points, normals, ok = camera.depth_to_points_and_normals(depth, K)
    assert points.shape == (H, W, 3)
    assert not ok[0].any() and not ok[:, -1].any()
    np.testing.assert_allclose(normals[ok], np.tile([0.0, 0.0, -1.0], (ok.sum(), 1)), atol=1e-12)
    # Tilted plane z = 1 + 0.5 x: normal proportional to (0.5, 0, -1), toward the camera.
    rays = camera.pixel_rays((H, W), K)
    tilted = 1.0 / (1.0 - 0.5 * rays[..., 0])
    tilted[10, 10] = 0.0
    _, n, ok = camera.depth_to_points_and_normals(tilted, K)
    expected = np.array([0.5, 0.0, -1.0]) / np.linalg.norm([0.5, 0.0, -1.0])
    np.testing.assert_allclose(n[ok], np.tile(expected, (ok.sum(), 1)), atol=1e-9)
    assert not ok[10, 10] and not ok[10, 11] and not ok[11, 10] and ok[12, 12]


def test_surface_samples_signed_distance_on_sphere():
    r = 0.05
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=r)
    s = SurfaceSamples.from_mesh(mesh, 20000, np.random.default_rng(0))
    assert len(s) == 20000
    s2 = SurfaceSamples.from_mesh(mesh, 20000, np.random.default_rng(0))
    np.testing.assert_array_equal(s.points, s2.points)
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0, atol=1e-12)
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    outside = dirs * (r + 0.01)
    inside = dirs * (r - 0.01)
    d_out, idx, n = s.signed_distance(outside)
    d_in, _, _ = s.signed_distance(inside)
    # Faceted sphere (sagitta ~0.1 mm) and finite sampling: within 0.3 mm of +-10 mm.
    np.testing.assert_allclose(d_out, 0.01, atol=3e-4)
    np.testing.assert_allclose(d_in, -0.01, atol=3e-4)
    assert idx.shape == (200,) and n.shape == (200, 3)
    # Definition check: (x - p)^T n with p the nearest sample.
    np.testing.assert_allclose(d_out, np.einsum("ij,ij->i", outside - s.points[idx], n))


def test_mesh_proximity_exact_on_box():
    mesh = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    prox = MeshProximity.from_mesh(mesh, 2000, np.random.default_rng(0), k=4)
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.4, 0.4, (2000, 3))
    _, d, _ = prox.closest(x)
    tri = np.asarray(mesh.triangles)
    every = trimesh.triangles.closest_point(np.tile(tri, (len(x), 1, 1)), np.repeat(x, len(tri), axis=0))
    d_ref = np.linalg.norm(every - np.repeat(x, len(tri), axis=0), axis=1).reshape(len(x), -1).min(axis=1)
    np.testing.assert_allclose(d, d_ref, atol=1e-15)


def test_mesh_proximity_near_sphere_matches_radius():
    r = 0.05
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=r)
    prox = MeshProximity.from_mesh(mesh, 20000, np.random.default_rng(0), k=4)
    x = mesh.vertices * 1.02
    _, d, _ = prox.closest(x)
    np.testing.assert_allclose(d, 0.02 * r, atol=1e-12)
    with pytest.raises(ValueError):
        MeshProximity.from_mesh(mesh, 10, np.random.default_rng(0), k=0)
