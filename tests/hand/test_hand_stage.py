"""Stage `hand` end to end on a tiny written sequence (no renderer), plus its configuration errors."""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from egoaero.config import ConfigError
from egoaero.hand.model import OpenHand
from egoaero.io import HandEstimates, RunLayout, SequenceMeta, SequenceWriter
from egoaero.pipeline import outputs
from egoaero.pipeline.hand import HAND, NO_ESTIMATES, hand_config
from egoaero.pipeline.stage import StageContext

from _scene import K, articulation, hand_pose, render

DEFAULTS = yaml.safe_load((Path(__file__).resolve().parents[2] / "conf" / "hand" / "default.yaml").read_text())
T = 6
BIAS = np.array([0.0, 0.0, 0.03])


def _params(**changes):
    hand = copy.deepcopy(DEFAULTS)
    for key, value in changes.items():
        section = hand
        *path, last = key.split(".")
        for p in path:
            section = section[p]
        section[last] = value
    return {"hand": hand}


@pytest.fixture(scope="module")
def sequences(tmp_path_factory):
    root = tmp_path_factory.mktemp("hand_stage")
    hand = OpenHand()
    state = hand.forward(np.stack([hand_pose(x=0.003 * t) for t in range(T)]), np.stack([articulation()] * T))
    frames = [render(hand, state.vertices[t], seed=t) for t in range(T)]
    valid = np.ones(T, bool)
    valid[3] = False  # one missed frame: interpolated
    est = HandEstimates(joints=np.where(valid[:, None, None], state.joints + BIAS, 0.0), valid=valid,
                        vertices=np.where(valid[:, None, None], state.vertices + BIAS, 0.0))
    paths = {}
    for name, estimates in (("with", est), ("without", None)):
        path = root / name
        with SequenceWriter(path, SequenceMeta(fps=30.0)) as w:
            w.write_K(K)
            for t, (depth, hand_mask, _) in enumerate(frames):
                stem = f"{t:06d}"
                w.write_frame(stem, np.zeros((*depth.shape, 3), np.uint8), depth)
                w.write_mask("hand", stem, hand_mask)
            if estimates is not None:
                w.write_hand_estimates(estimates)
            w.write_gt("hand_joints", state.joints)
            w.write_gt("hand_vertices", state.vertices)
        paths[name] = path
    return paths, state


def _run(seq, run, params):
    return HAND(StageContext(sequence=seq, run=RunLayout(run), params=params))


def test_stage_corrects_the_bias_and_writes_every_output(sequences, tmp_path):
    paths, state = sequences
    record = _run(paths["with"], tmp_path, _params())
    out = tmp_path / "hand"
    before = np.load(tmp_path / outputs.HAND_JOINTS_BEFORE)
    after = np.load(tmp_path / outputs.HAND_JOINTS_AFTER)
    valid = np.load(tmp_path / outputs.HAND_VALID)
    assert valid.all() and np.load(tmp_path / outputs.HAND_INTERPOLATED).tolist() == [0, 0, 0, 1, 0, 0]
    root_before = np.linalg.norm(before[:, 0] - state.joints[:, 0], axis=-1)
    root_after = np.linalg.norm(after[:, 0] - state.joints[:, 0], axis=-1)
    assert root_before.mean() > 0.025 and root_after.mean() < 0.3 * root_before.mean()
    vertices = np.load(tmp_path / outputs.HAND_VERTICES)
    assert vertices.dtype == np.float32 and vertices.shape == state.vertices.shape
    with np.load(tmp_path / outputs.HAND_MESH) as mesh:
        assert str(mesh["model"]) == "open_hand"
        assert mesh["faces"].shape[1] == 3 and mesh["label"].shape == mesh["chain_weight"].shape == (len(state.vertices[0]),)
    with np.load(tmp_path / outputs.HAND_CORRECTION) as corr:
        assert corr["delta"].shape == (T, 3) and corr["inliers"].shape == (T,) and (corr["inliers"] > 40).all()
        # translation only: the corrected joints are the joints before plus delta
        np.testing.assert_allclose(after - before, np.repeat(corr["delta"][:, None], 21, axis=1), atol=1e-12)
    assert record["hand"].startswith("hand/estimates.npz") and record["interpolated_frames"] == 1
    assert json.loads((out / "stage.json").read_text())["frames"] == T


def test_stage_is_deterministic(sequences, tmp_path):
    paths, _ = sequences
    _run(paths["with"], tmp_path / "a", _params())
    _run(paths["with"], tmp_path / "b", _params())
    for name in (outputs.HAND_JOINTS_AFTER, outputs.HAND_VERTICES):
        np.testing.assert_array_equal(np.load(tmp_path / "a" / name), np.load(tmp_path / "b" / name))


def test_a_sequence_without_estimates_gets_all_invalid_outputs(sequences, tmp_path):
    paths, _ = sequences
    record = _run(paths["without"], tmp_path, _params())
    assert record["hand"] == NO_ESTIMATES and record["model"] == "none"
    assert not np.load(tmp_path / outputs.HAND_VALID).any()
    assert np.isnan(np.load(tmp_path / outputs.HAND_JOINTS_AFTER)).all()
    assert np.load(tmp_path / outputs.HAND_JOINTS_AFTER).shape == (T, 21, 3)


def test_joints_only_estimates_get_a_fitted_mesh(sequences, tmp_path):
    paths, state = sequences
    seq = tmp_path / "seq"
    import shutil

    shutil.copytree(paths["with"], seq)
    with np.load(seq / "hand" / "estimates.npz") as npz:
        np.savez(seq / "hand" / "estimates.npz", joints=npz["joints"], valid=npz["valid"])
    record = _run(seq, tmp_path / "run", _params())
    assert record["model"] == "open_hand_fit"
    after = np.load(tmp_path / "run" / outputs.HAND_JOINTS_AFTER)
    assert np.linalg.norm(after[:, 0] - state.joints[:, 0], axis=-1).mean() < 0.01


def test_gt_provider_is_the_oracle(sequences, tmp_path):
    paths, state = sequences
    record = _run(paths["without"], tmp_path, _params(provider="gt", **{"depth_correction.enabled": False}))
    assert record["model"] == "open_hand"
    np.testing.assert_allclose(np.load(tmp_path / outputs.HAND_JOINTS_AFTER), state.joints)


@pytest.mark.parametrize("changes, message", [
    ({"provider": "hamer"}, "provider must be one of"),
    ({"depth_correction.kernel": "welsch"}, "kernel must be one of"),
    ({"depth_correction.smoothing.window": 4}, "odd"),
    ({"max_gap": "8"}, "hand.max_gap must be int"),
    ({"depth_correction.windw_px": 2}, "did you mean 'window_px'"),
])
def test_config_errors_name_the_key(changes, message):
    with pytest.raises(ConfigError, match=message):
        hand_config(_params(**changes))


def test_hawor_without_a_mano_model_fails_at_start_in_one_line(sequences, tmp_path):
    paths, _ = sequences
    with pytest.raises(ConfigError) as err:
        _run(paths["with"], tmp_path, _params(provider="hawor_file"))
    text = str(err.value)
    assert "hand.mano_model_path" in text and "egoaero[mano]" in text and "\n" not in text
    assert not (tmp_path / "hand").exists()
