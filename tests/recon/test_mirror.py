"""The mirror-plane prior on generated partial surfaces: a box seen on three faces gets the three it never showed;
an irregular tetrahedron has no mirror plane; space the views saw past overrules a plane."""

from __future__ import annotations

import numpy as np

from egoaero.recon.completion import oriented_normals
from egoaero.recon.mirror import MirrorConfig, mirror_prior

CFG = MirrorConfig()
AXES = np.eye(3)
HALF = np.array([0.04, 0.03, 0.06])  # the box's half extents
CAMERA = np.array([-0.6, -0.5, 0.7])  # sees its -x, -y and +z faces


def _seen(points: np.ndarray, camera: np.ndarray = CAMERA) -> tuple[np.ndarray, np.ndarray]:
    toward = camera - points
    return points, oriented_normals(points, toward / np.linalg.norm(toward, axis=1, keepdims=True), 16)


def _box_faces(rng: np.random.Generator, n: int = 3000) -> np.ndarray:
    faces = []
    for axis, sign in [(0, -1), (1, -1), (2, 1)]:
        p = rng.uniform(-HALF, HALF, (n, 3))
        p[:, axis] = sign * HALF[axis]
        faces.append(p)
    return np.concatenate(faces) + rng.normal(0, 3e-4, (3 * n, 3))


def _outside_box(points: np.ndarray) -> np.ndarray:
    """The views saw all round the box: whatever is outside it."""
    return np.any(np.abs(points) > HALF + 1e-3, axis=1)


def _distance_to_box(points: np.ndarray) -> np.ndarray:
    outside = np.linalg.norm(np.maximum(np.abs(points) - HALF, 0.0), axis=1)
    inside = np.min(HALF - np.abs(points), axis=1)
    return np.where(outside > 0, outside, inside)


def test_a_box_seen_on_three_faces_gets_the_other_three():
    rng = np.random.default_rng(0)
    surface, normals = _seen(_box_faces(rng))
    prior = mirror_prior(surface, normals, AXES, _outside_box, CFG)
    assert prior is not None and len(prior.plane_normals) >= 2
    for u, d in zip(prior.plane_normals, prior.plane_offsets):
        assert np.max(np.abs(u)) > np.cos(np.radians(1.0))  # a face's normal: the box's own planes
        assert abs(d) < 1e-3                                 # through its centre
    pts = prior.completion.points
    assert np.percentile(_distance_to_box(pts), 95) < 2.5e-3  # the offsets within about 1 mm
    for axis in (0, 1):  # the back and the far side, which no view saw
        assert np.mean(pts[:, axis] > HALF[axis] - 1e-3) > 0.1
    # outward normals on the unseen faces: +x there
    far = pts[:, 0] > HALF[0] - 1e-3
    assert np.mean(prior.completion.normals[far, 0] > 0.9) > 0.95


def test_an_irregular_tetrahedron_has_no_mirror_plane():
    rng = np.random.default_rng(1)
    corners = np.array([[0.0, 0.0, 0.0], [0.11, 0.01, 0.0], [0.03, 0.07, 0.0], [0.02, 0.015, 0.09]])
    faces = [(0, 1, 3), (1, 2, 3), (0, 2, 3)]  # the three a camera above sees; the base is unseen
    pts = []
    for a, b, c in faces:
        u, v = rng.uniform(size=(2, 3000))
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        pts.append(corners[a] + u[:, None] * (corners[b] - corners[a]) + v[:, None] * (corners[c] - corners[a]))
    surface = np.concatenate(pts) + rng.normal(0, 3e-4, (9000, 3))
    centroid = corners.mean(axis=0)
    planes = []
    for a, b, c in [(0, 1, 3), (1, 2, 3), (0, 2, 3), (0, 1, 2)]:
        n = np.cross(corners[b] - corners[a], corners[c] - corners[a])
        n /= np.linalg.norm(n)
        n = n if n @ (corners[a] - centroid) > 0 else -n
        planes.append((n, n @ corners[a]))

    def outside(points: np.ndarray) -> np.ndarray:
        return np.any(np.stack([points @ n - d > 1e-3 for n, d in planes]), axis=0)
    _, normals = _seen(surface, centroid + np.array([0.0, 0.0, 1.0]))
    assert mirror_prior(surface, normals, AXES, outside, CFG) is None


def test_space_the_views_saw_past_overrules_a_plane():
    # The same three faces, but the views saw past where the box's back and far side would be (a thin shell).
    rng = np.random.default_rng(2)
    surface, normals = _seen(_box_faces(rng))

    def shell(points: np.ndarray) -> np.ndarray:
        return _outside_box(points) | (points[:, 0] > -HALF[0] + 0.01) & (points[:, 1] > -HALF[1] + 0.01)
    assert mirror_prior(surface, normals, AXES, shell, CFG) is None
    assert mirror_prior(surface, normals, AXES, _outside_box, CFG) is not None


def test_the_prior_is_deterministic_and_can_be_switched_off():
    rng = np.random.default_rng(3)
    surface, normals = _seen(_box_faces(rng, n=1500))
    a = mirror_prior(surface, normals, AXES, _outside_box, CFG)
    b = mirror_prior(surface, normals, AXES, _outside_box, CFG)
    assert a is not None and b is not None and np.array_equal(a.completion.points, b.completion.points)
    assert mirror_prior(surface, normals, AXES, _outside_box, MirrorConfig(enabled=False)) is None
