"""The neural object field on exact renders of a box + cylinder seen from six views around its top: a closed
mesh near the truth, the ObjectField protocol, determinism, and bad input."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from egoaero.geometry import se3, so3
from egoaero.geometry.camera import backproject
from egoaero.geometry.plane import Plane
from egoaero.metrics.mesh import mesh_metrics
from egoaero.object.field import ObjectField
from egoaero.recon.mirror import Mirror
from egoaero.recon.neural_field import NeuralFieldConfig, NeuralObjectField, View, extract_mesh
from egoaero.recon.reconstruct import clean

# The exact z-buffer renderer and test object of tests/object, loaded by path (test directories are not packages).
_spec = importlib.util.spec_from_file_location("object_render", Path(__file__).parents[1] / "object" / "conftest.py")
assert _spec is not None and _spec.loader is not None
_render = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = _render  # its dataclasses look their module up
_spec.loader.exec_module(_render)
K_DEFAULT, box_and_cylinder_mesh, render_depth = _render.K_DEFAULT, _render.box_and_cylinder_mesh, _render.render_depth

# The table under the box's bottom face (z = -1.5 cm), its normal into the table.
TABLE = Plane(np.array([0.0, 0.0, -1.0]), -0.015)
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


def _pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Rotation (deg) and translation (mm, at the object's origin) between two object-to-camera poses."""
    e = se3.inverse(a) @ b
    return float(np.degrees(so3.angle(e[:3, :3]))), 1e3 * float(np.linalg.norm(e[:3, 3]))


def test_joint_refinement_pulls_perturbed_keyframe_poses_back(views):
    rng = np.random.default_rng(3)
    noisy = [views[0]]
    for v in views[1:]:
        axis = rng.normal(size=3)
        kick = se3.make_pose(so3.exp(np.radians(2.5) * axis / np.linalg.norm(axis)), rng.normal(0, 0.002, 3))
        noisy.append(View(v.depth, v.K, v.pose @ kick, v.object_mask))
    # No mirror prior: its planes are found on the perturbed poses' surface, and its points (canonical, fixed)
    # hold the surface where those poses put it (refinement: 2.5 -> 2.7 deg with it).
    cfg = NeuralFieldConfig(iterations=400, rays_per_step=512, eikonal_points=512, pixel_stride=3,
                            refine_poses=True, mirror=dataclasses.replace(FAST.mirror, enabled=False))
    field = NeuralObjectField.fit(noisy, cfg, [TABLE])
    assert field.symmetry is None
    before = np.array([_pose_error(v.pose, n.pose) for v, n in zip(views[1:], noisy[1:])])
    after = np.array([_pose_error(v.pose, p) for v, p in zip(views[1:], field.view_poses[1:])])
    np.testing.assert_array_equal(field.view_poses[0], views[0].pose)  # the first view anchors the frame
    # Measured: 2.5 deg -> 2.15 deg mean after 400 iterations (the pipeline runs 1500); a refinement that did
    # nothing, or pushed the poses the wrong way, fails.
    assert after[:, 0].mean() < 0.9 * before[:, 0].mean(), (before, after)
    fixed = NeuralObjectField.fit(noisy, dataclasses.replace(cfg, refine_poses=False, iterations=20), [TABLE])
    np.testing.assert_allclose(fixed.view_poses, np.stack([n.pose for n in noisy]), atol=1e-9)


def test_the_support_plane_bounds_the_unseen_underside(views):
    floor = TABLE.offset  # the box's bottom face: no view sees it (all look from 35-45 deg above)
    field = NeuralObjectField.fit(views, FAST, [TABLE])
    mesh = clean(extract_mesh(field, resolution=64))
    step = 2 * field.half_extent / 63
    assert mesh.bounds[0, 2] > floor - step, (mesh.bounds, step)


def _front_views(mesh: trimesh.Trimesh) -> list[View]:
    """Three views of the mesh from the front (-y), 30 deg apart, 35 deg above."""
    out = []
    for az in (-30, 0, 30):
        a, e = np.radians(az - 90), np.radians(35)
        T = _look_at(0.4 * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]))
        depth, mask = render_depth(mesh, T, K_DEFAULT)
        out.append(View(depth, K_DEFAULT, T, mask))
    return out


def test_a_cylinder_seen_from_one_side_is_completed_behind_its_axis():
    cylinder = trimesh.creation.cylinder(radius=0.033, height=0.12, sections=48)
    out = _front_views(cylinder)  # the back half is never seen
    back = cylinder.sample(3000, seed=0)
    back = back[(back[:, 1] > 0.02) & (np.abs(back[:, 2]) < 0.05)]  # the wall behind the axis

    def back_error_mm(cfg: NeuralFieldConfig) -> tuple[float, NeuralObjectField]:
        field = NeuralObjectField.fit(out, cfg)
        mesh = clean(extract_mesh(field, resolution=64))
        return 1e3 * float(np.median(trimesh.proximity.closest_point(mesh, back)[1])), field

    with_prior, field = back_error_mm(FAST)
    no_revolution = dataclasses.replace(FAST, symmetry=dataclasses.replace(FAST.symmetry, enabled=False))
    tube_only, tubed = back_error_mm(no_revolution)
    without, _ = back_error_mm(dataclasses.replace(no_revolution, tube=dataclasses.replace(FAST.tube, enabled=False),
                                                   mirror=dataclasses.replace(FAST.mirror, enabled=False)))
    assert field.symmetry is not None and abs(field.symmetry.axis[2]) > 0.99
    assert field.tube is None and tubed.tube is not None  # the revolution fits all of it: nothing left to a tube
    # Measured: the back wall 0.76 mm off (median) with the revolution prior, 0.88 without it (its circular
    # cross-sections, the tube prior, beside mirror planes), 8.2 mm with no prior (closed a few mm behind the axis).
    assert with_prior < 2.5 and tube_only < 2.5 and without > 2 * max(with_prior, tube_only), (with_prior,
                                                                                               tube_only, without)


def test_a_box_seen_from_the_front_is_completed_behind_by_its_mirror_planes():
    box = trimesh.creation.box(extents=[0.08, 0.05, 0.12])
    out = _front_views(box)  # the back face is never seen
    back = box.sample(3000, seed=0)
    back = back[back[:, 1] > 0.025 - 1e-6]  # the back face

    def back_error_mm(cfg: NeuralFieldConfig) -> tuple[float, NeuralObjectField]:
        field = NeuralObjectField.fit(out, cfg)
        mesh = clean(extract_mesh(field, resolution=64))
        return 1e3 * float(np.median(trimesh.proximity.closest_point(mesh, back)[1])), field

    with_prior, field = back_error_mm(FAST)
    without, _ = back_error_mm(dataclasses.replace(FAST, mirror=dataclasses.replace(FAST.mirror, enabled=False)))
    assert isinstance(field.symmetry, Mirror)
    assert any(abs(u[1]) > 0.99 for u in field.symmetry.plane_normals)  # the plane between front and back
    # Measured: the back face 1.9 mm off (median) with the planes, 4.3 mm without.
    assert with_prior < 2.5 and without > 1.5 * with_prior, (with_prior, without)


def test_the_convex_bound_pulls_the_field_in_towards_what_was_seen():
    box = trimesh.creation.box(extents=[0.08, 0.05, 0.12])
    out = _front_views(box)
    seen = np.concatenate([se3.transform_points(se3.inverse(v.pose), backproject(v.depth, v.K, v.object_mask)[0])
                           for v in out])
    no_prior = dataclasses.replace(FAST, mirror=dataclasses.replace(FAST.mirror, enabled=False))
    bounded = NeuralObjectField.fit(out, dataclasses.replace(no_prior, convex_bound=True))
    free = NeuralObjectField.fit(out, no_prior)
    reach = {}
    for name, f in (("bounded", bounded), ("free", free)):
        mesh = clean(extract_mesh(f, resolution=64))
        reach[name] = float(mesh.bounds[1, 1] - seen[:, 1].max())  # how far behind the farthest seen point
    # Measured: 8.4 mm behind the farthest seen point with the bound (a soft penalty at the cube's samples, so
    # it overshoots the 3 mm margin), 15.7 mm without.
    step = 2 * bounded.half_extent / 63
    assert reach["bounded"] < 0.7 * reach["free"] and reach["free"] - reach["bounded"] > 2 * step, reach
