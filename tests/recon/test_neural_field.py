"""The neural object field on exact renders of a box + cylinder seen from six views around its top: a closed
mesh near the truth, the ObjectField protocol, determinism, and bad input."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from egoaero.geometry import se3
from egoaero.metrics.mesh import mesh_metrics
from egoaero.object.field import ObjectField
from egoaero.recon.neural_field import NeuralFieldConfig, NeuralObjectField, View, extract_mesh
from egoaero.recon.reconstruct import clean

# The exact z-buffer renderer and test object of tests/object, loaded by path (test directories are not packages).
_spec = importlib.util.spec_from_file_location("object_render", Path(__file__).parents[1] / "object" / "conftest.py")
assert _spec is not None and _spec.loader is not None
_render = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = _render  # its dataclasses look their module up
_spec.loader.exec_module(_render)
K_DEFAULT, box_and_cylinder_mesh, render_depth = _render.K_DEFAULT, _render.box_and_cylinder_mesh, _render.render_depth

FAST = NeuralFieldConfig(iterations=300, rays_per_step=512, eikonal_points=512, pixel_stride=3)


def _look_at(eye: np.ndarray) -> np.ndarray:
    """(4,4) object-to-camera pose of a camera at `eye` (object frame) looking at the origin, z up."""
    z = -eye / np.linalg.norm(eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return se3.inverse(se3.make_pose(np.stack([x, np.cross(z, x), z], axis=1), eye))


@pytest.fixture(scope="module")
def views() -> list[View]:
    out = []
    for az, el in [(0, 40), (60, 35), (120, 45), (180, 40), (240, 35), (300, 45)]:
        a, e = np.radians(az), np.radians(el)
        T = _look_at(0.4 * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]))
        depth, mask = render_depth(box_and_cylinder_mesh(), T, K_DEFAULT)
        out.append(View(depth, K_DEFAULT, T, mask))
    return out


@pytest.fixture(scope="module")
def trained(views) -> NeuralObjectField:
    return NeuralObjectField.fit(views, FAST)


def test_the_field_closes_a_watertight_mesh_near_the_truth(trained):
    mesh = extract_mesh(trained, resolution=64)
    assert mesh is not None
    mesh = clean(mesh)
    assert mesh.is_watertight
    m = mesh_metrics(mesh, box_and_cylinder_mesh(), n_samples=5000, seed=0, fscore_threshold=0.005)
    assert m["chamfer_mm"] < 6.0 and m["fscore_5mm"] > 0.5, m


def test_the_field_is_an_object_field_with_a_unit_gradient_near_the_surface(trained):
    assert isinstance(trained, ObjectField) and trained.ready
    surface = box_and_cylinder_mesh().sample(200, seed=0)
    sdf, grad, known = trained.sdf_and_gradient(surface)
    assert known.all()
    assert np.median(np.abs(sdf)) < 0.004
    assert 0.7 < np.median(np.linalg.norm(grad, axis=1)) < 1.3
    far = np.array([[1.0, 1.0, 1.0]])
    assert np.isnan(trained.sdf(far)).all() and not trained.sdf_and_gradient(far).known.any()


def test_same_seed_same_field(views):
    cfg = NeuralFieldConfig(iterations=15, rays_per_step=128, eikonal_points=64, pixel_stride=6)
    a, b = NeuralObjectField.fit(views, cfg), NeuralObjectField.fit(views, cfg)
    pts = np.random.default_rng(0).uniform(-0.03, 0.03, (50, 3))
    np.testing.assert_array_equal(a.sdf(pts), b.sdf(pts))


def test_views_without_object_pixels_are_an_error(views):
    empty = View(np.zeros((40, 40)), K_DEFAULT, np.eye(4), np.zeros((40, 40), bool))
    with pytest.raises(ValueError, match="object pixels"):
        NeuralObjectField.fit([empty], FAST)
    with pytest.raises(ValueError, match="at least one"):
        NeuralObjectField.fit([], FAST)
