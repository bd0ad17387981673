"""The support prior: the table under an object found in a keyframe crop, none when the object is lifted."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh

from egoaero.geometry import se3
from egoaero.recon.neural_field import View
from egoaero.recon.support import SupportConfig, support_plane, table_support

_spec = importlib.util.spec_from_file_location("object_render", Path(__file__).parents[1] / "object" / "conftest.py")
assert _spec is not None and _spec.loader is not None
_render = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = _render
_spec.loader.exec_module(_render)
K, box_and_cylinder_mesh, render_depth = _render.K_DEFAULT, _render.box_and_cylinder_mesh, _render.render_depth

TABLE_Z = -0.015  # the box's bottom face (object frame): the object stands on the table


def _look_at(eye: np.ndarray) -> np.ndarray:
    z = -eye / np.linalg.norm(eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return se3.inverse(se3.make_pose(np.stack([x, np.cross(z, x), z], axis=1), eye))


def _view(lift: float) -> View:
    """The object `lift` metres above a table, seen from 45 deg above; the table fills the crop around it."""
    obj = box_and_cylinder_mesh()
    obj.apply_translation([0.0, 0.0, lift])
    table = trimesh.creation.box(extents=(0.6, 0.6, 0.01))
    table.apply_translation([0.0, 0.0, TABLE_Z - 0.005])
    T = _look_at(np.array([0.25, 0.05, 0.25]))
    depth, covered = render_depth(trimesh.util.concatenate([obj, table]), T, K)
    obj_depth, obj_mask = render_depth(obj, T, K)
    mask = obj_mask & (np.abs(obj_depth - depth) < 1e-4)
    # The object frame is the resting object's: a lifted object is the canonical one moved up.
    return View(depth, K, T @ se3.make_pose(np.eye(3), [0.0, 0.0, lift]), mask)


@pytest.fixture(scope="module")
def resting() -> View:
    return _view(0.0)


def test_the_table_under_the_object_is_its_support(resting):
    plane, same = support_plane(resting, SupportConfig())
    assert plane is not None
    assert plane.normal[2] < -0.999  # into the table: below the object is beyond it
    truth = box_and_cylinder_mesh()
    s = plane.signed_distance(np.asarray(truth.vertices))
    assert abs(s.max()) < 1e-3  # the bottom face lies on it, the rest in front of it


def test_no_support_when_the_object_is_lifted_or_the_prior_is_off(resting):
    assert support_plane(_view(0.05), SupportConfig())[0] is None
    assert table_support([resting], SupportConfig(enabled=False)) == ([], [resting])
    assert len(table_support([resting, resting], SupportConfig())[0]) == 2


def test_a_mask_bleeding_onto_the_table_gives_the_table_back():
    lifted = _view(0.05)
    bled = cv2.dilate(lifted.object_mask.astype(np.uint8), np.ones((15, 15), np.uint8)).astype(bool)
    # A mask grown onto the table below the lifted object: without the cleaning it would touch the plane.
    plane, cleaned = support_plane(dataclasses.replace(lifted, object_mask=bled), SupportConfig())
    assert plane is None
    extra = bled & ~lifted.object_mask & (lifted.depth > 0)
    assert extra.sum() > 500 and not (cleaned.object_mask & extra).any()
    assert (cleaned.object_mask & lifted.object_mask).sum() > 0.95 * lifted.object_mask.sum()


def test_no_support_without_background_depth(resting):
    bare = View(np.where(resting.object_mask, resting.depth, 0.0), K, resting.pose, resting.object_mask)
    assert support_plane(bare, SupportConfig()) == (None, bare)

