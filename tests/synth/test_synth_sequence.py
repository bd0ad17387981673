"""The generator's ground truth against its own rendering, determinism and the estimator's errors."""

import hashlib
from pathlib import Path

import numpy as np
import pytest

from egoaero.config import compose
from egoaero.io import Sequence, validate_sequence
from egoaero.pipeline.synth import synth_config
from egoaero.synth.generate import SynthPipeline


def _generate(out: Path, seed: int, **kw):
    cfg = synth_config(compose(["synth.width=320", "synth.height=240", "synth.focal=300"]), frames=24)
    return SynthPipeline(cfg, seed=seed, motion=kw.get("motion", "push"), hard=kw.get("hard", False),
                         object_name=kw.get("object", "box")).run(out)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    a, b = root / "a", root / "b"
    return _generate(a, 4), a, b


def _digest(path: Path) -> str:
    return hashlib.sha256(b"".join(p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file())).hexdigest()


def test_same_seed_same_sequence(generated):
    _, a, b = generated
    _generate(b, 4)
    assert _digest(a) == _digest(b)


def test_ground_truth_matches_the_rendering(generated):
    _, a, _ = generated
    seq = validate_sequence(a)
    gt = seq.gt
    import trimesh

    mesh = trimesh.load(str(gt.object_mesh), force="mesh")
    t = 0
    mask = seq.object_mask(t)
    pose = gt.object_poses[t]
    v = mesh.vertices @ pose[:3, :3].T + pose[:3, 3]
    uv = v[:, :2] / v[:, 2:] * np.diag(seq.K)[:2] + seq.K[:2, 2]
    ys, xs = np.nonzero(mask)
    # the projected ground-truth mesh bounds the rendered mask to within 2 px
    assert abs(uv[:, 0].min() - xs.min()) < 2 and abs(uv[:, 0].max() - xs.max()) < 2
    assert abs(uv[:, 1].min() - ys.min()) < 2 and abs(uv[:, 1].max() - ys.max()) < 2
    # depth on the object agrees with the posed mesh's depth range (noise is millimetres)
    d = seq.depth(t)[mask & (seq.depth(t) > 0)]
    assert v[:, 2].min() - 0.01 < np.median(d) < v[:, 2].max() + 0.01


def test_estimator_has_a_depth_bias_and_missed_frames(generated):
    _, a, _ = generated
    seq = Sequence.open(a)
    est = seq.hand_estimates()
    gt = seq.gt.hand_joints
    ok = est.valid
    assert (~ok).any() and ok.mean() > 0.85
    root_err = np.linalg.norm(est.joints[ok, 0] - gt[ok, 0], axis=1)
    assert 0.015 < np.median(root_err) < 0.06
    # contacts: the thumb or a fingertip touches while grasped
    contacts, grasped = seq.gt.contacts, seq.gt.load("grasped")
    assert contacts[grasped].any(axis=1).mean() > 0.9


def test_hard_mode_hides_the_object_and_degrades_masks(tmp_path):
    report = _generate(tmp_path / "h", 2, hard=True, motion="pick_place", object="can")
    seq = Sequence.open(tmp_path / "h")
    vis = seq.gt.load("object_visibility")
    assert report.hidden_frames >= 5 and (vis < 0.01).sum() == report.hidden_frames
    assert report.object_rotation_deg > 120
    empty = [i for i in range(seq.num_frames) if not seq.object_mask(i).any()]
    assert len(empty) >= report.hidden_frames  # hidden frames plus missed mask frames
