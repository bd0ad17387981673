"""Refine-and-align: a transformed, rescaled, noised copy of a mesh is brought back onto the original."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from egoaero.geometry import so3
from egoaero.recon.align import AlignConfig, align_similarity


def _asymmetric_mesh() -> trimesh.Trimesh:
    """A mug-like shape without symmetries: a box body, an off-centre cylinder and a small knob."""
    body = trimesh.creation.box((0.08, 0.05, 0.11))
    handle = trimesh.creation.cylinder(radius=0.012, height=0.06)
    handle.apply_translation((0.05, 0.0, 0.02))
    knob = trimesh.creation.icosphere(subdivisions=2, radius=0.015)
    knob.apply_translation((-0.02, 0.03, 0.05))
    return trimesh.util.concatenate([body, handle, knob])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_scale_and_pose_of_a_noisy_copy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    truth = _asymmetric_mesh()
    R, s, t = so3.random_rotation(rng), rng.uniform(0.3, 3.0), rng.normal(0.0, 0.5, 3)
    copy = truth.copy()
    copy.vertices = s * truth.vertices @ R.T + t + rng.normal(0.0, 0.0005 * s, truth.vertices.shape)
    source = np.asarray(copy.sample(4000, seed=seed))
    target = np.asarray(truth.sample(4000, seed=seed + 10))
    res = align_similarity(source, target, AlignConfig())
    T = res.transform
    assert abs(T.scale * s - 1.0) < 0.01                                    # scale within 1%
    assert np.degrees(so3.geodesic_distance(T.R @ R, np.eye(3))) < 1.0      # rotation within 1 deg
    back = T.apply(s * truth.vertices @ R.T + t)
    assert np.linalg.norm(back - truth.vertices, axis=1).max() < 0.002     # every vertex within 2 mm


def test_too_few_samples_is_an_error() -> None:
    with pytest.raises(ValueError, match="at least 10"):
        align_similarity(np.zeros((3, 3)), np.zeros((100, 3)), AlignConfig())
