"""Head motion: the realised extents over the clip stay inside the configured ranges."""

import numpy as np
import pytest

from egoaero.config import compose
from egoaero.geometry import so3
from egoaero.pipeline.synth import synth_config
from egoaero.synth.camera_path import head_trajectory, rotation_extent, translation_extent


@pytest.fixture(scope="module")
def head():
    return synth_config(compose()).head


def _gazes(frames: int) -> dict[str, np.ndarray]:
    s = np.linspace(0.0, 1.0, frames)[:, None]
    return {
        "static": np.tile([0.0, 0.0, 0.08], (frames, 1)),
        # the object slides 25 cm sideways and is lifted: following it alone turns the head > 15 degrees
        "following": np.array([0.0, -0.12, 0.08]) + s * [0.05, 0.25, 0.10],
    }


def _pairwise_max_angle_deg(R: np.ndarray) -> float:
    return float(np.rad2deg(so3.geodesic_distance(R[:, None], R[None, :]).max()))


@pytest.mark.parametrize("gaze_kind", ["static", "following"])
def test_realised_head_extents_are_in_the_configured_ranges(head, gaze_kind):
    frames = 90
    rot_lo, rot_hi = head.rotation_range_deg
    tr_lo, tr_hi = head.translation_range
    for seed in range(6):
        poses, info = head_trajectory(np.random.default_rng(seed), frames, 30.0, _gazes(frames)[gaze_kind], head)
        rot = _pairwise_max_angle_deg(poses[:, :3, :3])  # independent of the generator's own measure
        trans = float(np.linalg.norm(poses[:, None, :3, 3] - poses[None, :, :3, 3], axis=-1).max())
        assert rot_lo - 1e-6 <= rot <= rot_hi + 1e-6, (seed, rot)
        assert tr_lo - 1e-9 <= trans <= tr_hi + 1e-9, (seed, trans)
        # the extent is the drawn one, jitter included
        assert rot == pytest.approx(info["head_rotation_range_deg"], abs=1e-5)
        assert trans == pytest.approx(info["head_translation_range_m"], abs=1e-8)
        assert info["head_rotation_extent_deg"] == pytest.approx(rot, abs=1e-5)
        # smooth: no frame-to-frame jump beyond a degree / a centimetre at 30 fps
        steps = np.rad2deg(so3.geodesic_distance(poses[:-1, :3, :3], poses[1:, :3, :3]))
        assert steps.max() < 1.0 and np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1).max() < 0.01


def test_extent_helpers():
    R = so3.exp(np.array([[0, 0, 0], [0, 0, np.deg2rad(4.0)], [0, 0, np.deg2rad(-6.0)]]))
    assert np.rad2deg(rotation_extent(R)) == pytest.approx(10.0)
    assert translation_extent(np.array([[0, 0, 0], [0.03, 0.04, 0], [0.01, 0, 0]])) == pytest.approx(0.05)
    assert rotation_extent(R[:1]) == 0.0 and translation_extent(np.zeros((1, 3))) == 0.0
