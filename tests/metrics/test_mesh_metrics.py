import time

import numpy as np
import pytest
import trimesh

from egoaero.metrics import mesh_metrics
from egoaero.metrics.mesh import fscore, surface_distances

R = 0.05
KEYS = {"chamfer_mm", "accuracy_mm", "completion_mm", "fscore_5mm"}


@pytest.fixture(scope="module")
def sphere():
    return trimesh.creation.icosphere(subdivisions=4, radius=R)


def test_identical_meshes(sphere):
    m = mesh_metrics(sphere, sphere.copy(), n_samples=5000, seed=0, fscore_threshold=0.005)
    assert set(m) == KEYS
    assert m["chamfer_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["accuracy_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["completion_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["fscore_5mm"] == 1.0


def test_scaled_sphere(sphere):
    scaled = sphere.copy()
    scaled.apply_scale(1.01)
    t0 = time.perf_counter()
    m = mesh_metrics(scaled, sphere, n_samples=10000, seed=1, fscore_threshold=0.005)
    elapsed = time.perf_counter() - t0
    # Each point's distance is 1% of its face plane's distance from the centre,
    # which is within 0.2% of the radius for this icosphere: 0.5 mm.
    h = np.abs(np.einsum("ij,ij->i", sphere.triangles_center, sphere.face_normals))
    lo, hi = 0.01 * h.min() * 1000.0, 0.01 * R * 1000.0
    for key in ("accuracy_mm", "completion_mm", "chamfer_mm"):
        assert lo - 1e-9 <= m[key] <= hi * 1.01 + 1e-9, (key, m[key])
    assert m["chamfer_mm"] == pytest.approx(0.5, rel=5e-3)
    assert m["fscore_5mm"] == 1.0
    assert mesh_metrics(scaled, sphere, n_samples=2000, seed=1, fscore_threshold=0.0004)["fscore_5mm"] == 0.0
    assert elapsed < 1.5


def test_accuracy_and_completion_are_directional():
    # Reconstruction = half of the truth box: accurate (on the surface) but incomplete.
    truth = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    half = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    keep = half.triangles_center[:, 0] > 0.049  # only the +x face
    half.update_faces(keep)
    half.remove_unreferenced_vertices()
    m = mesh_metrics(half, truth, n_samples=20000, seed=2, fscore_threshold=0.005)
    assert m["accuracy_mm"] == pytest.approx(0.0, abs=1e-9)
    # Truth samples: 1/6 on the +x face (0), the rest at mean distance to that face.
    # Four side faces: distance from (x, y) to the +x face square = 0.05 - x, mean 50 mm;
    # the -x face: distance 100 mm. Expected mean = (4 * 50 + 100) / 6 = 50 mm.
    assert m["completion_mm"] == pytest.approx(50.0, rel=0.02)
    assert m["chamfer_mm"] == pytest.approx(0.5 * m["completion_mm"], rel=1e-12)
    assert 0.0 < m["fscore_5mm"] < 1.0


def _brute_force_distance(mesh, points):
    tri = np.asarray(mesh.triangles)
    out = np.empty(len(points))
    for i, p in enumerate(points):
        c = trimesh.triangles.closest_point(tri, np.repeat(p[None], len(tri), axis=0))
        out[i] = np.linalg.norm(c - p, axis=1).min()
    return out


def test_deterministic_and_matches_exhaustive_search():
    truth = trimesh.creation.icosphere(subdivisions=3, radius=R)
    rng = np.random.default_rng(3)
    noisy = truth.copy()
    noisy.vertices = noisy.vertices + rng.normal(0.0, 0.002, noisy.vertices.shape)
    a = mesh_metrics(noisy, truth, n_samples=3000, seed=4, fscore_threshold=0.005)
    b = mesh_metrics(noisy, truth, n_samples=3000, seed=4, fscore_threshold=0.005)
    assert a == b
    assert a != mesh_metrics(noisy, truth, n_samples=3000, seed=5, fscore_threshold=0.005)
    d = surface_distances(noisy, truth, n_samples=3000, rng=np.random.default_rng(5))
    samples, _ = trimesh.sample.sample_surface(noisy, 3000, seed=np.random.default_rng(5))
    # trimesh.proximity.closest_point misses the nearest face for some of these
    # points; a search over every face is the reference.
    np.testing.assert_allclose(d[:400], _brute_force_distance(truth, samples[:400]), atol=1e-15)


def test_fscore_definition():
    acc = np.array([0.001, 0.002, 0.01, 0.02])  # precision 0.5
    comp = np.array([0.001, 0.001, 0.001, 0.01])  # recall 0.75
    assert fscore(acc, comp, threshold=0.005) == pytest.approx(2 * 0.5 * 0.75 / 1.25)
    assert fscore(np.array([1.0]), np.array([1.0]), threshold=0.005) == 0.0
