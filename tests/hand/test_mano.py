"""MANO through smplx: one-line errors without the extra or the model file, and (with smplx) the outputs."""

import pickle
import sys
import types

import numpy as np
import pytest

from egoaero.cli_support import fail_on_user_error
from egoaero.config import ConfigError
from egoaero.geometry import so3
from egoaero.hand.mano import (MISSING_PACKAGE, TIP_VERTICES, ManoError, ManoHand, load_mano, load_model_data)
from egoaero.hand.skeleton import BONE_PARENTS, FINGER_BONES, FINGER_KEYPOINTS

V = 778


def _fake_model() -> dict:
    """A tiny MANO-shaped model: each vertex rigidly on one bone, no pose blend shapes, small shape blend shapes."""
    rng = np.random.default_rng(0)
    v = rng.normal(0.0, 0.03, (V, 3))
    bone = np.arange(V) % 16
    weights = np.eye(16)[bone]
    j_reg = weights.T / weights.sum(axis=0)[:, None]  # a joint is the mean of its bone's vertices
    return {"v_template": v, "shapedirs": rng.normal(0.0, 1e-3, (V, 3, 10)), "posedirs": np.zeros((V, 3, 135)),
            "J_regressor": j_reg, "weights": weights,
            "kintree_table": np.stack([np.where(BONE_PARENTS < 0, 2**32 - 1, BONE_PARENTS), np.arange(16)]),
            "f": np.arange(V - V % 3).reshape(-1, 3), "hands_components": np.eye(45), "hands_mean": np.zeros(45)}


def _one_line(err: pytest.ExceptionInfo) -> str:
    message = str(err.value)
    assert "\n" not in message and message
    return message


def test_missing_smplx_is_one_line_naming_the_extra(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "smplx", None)  # `import smplx` now fails as if it were not installed
    with pytest.raises(ManoError) as err:
        load_mano(tmp_path / "MANO_RIGHT.pkl")
    assert _one_line(err) == MISSING_PACKAGE == "MANO needs the optional extra: pip install 'egoaero[mano]' (smplx)"
    assert isinstance(err.value, ConfigError)  # a user error: one line and exit 2 in the CLI and the stages


def test_missing_model_path_is_one_line_naming_the_path(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "smplx", types.ModuleType("smplx"))  # past the package check
    missing = tmp_path / "nowhere" / "MANO_RIGHT.pkl"
    with pytest.raises(ManoError) as err:
        ManoHand(missing)
    message = _one_line(err)
    assert message.startswith(str(missing)) and "MANO_RIGHT.pkl from https://mano.is.tue.mpg.de" in message
    # a folder without the file names the file it looked for; a left hand asks for MANO_LEFT.pkl
    with pytest.raises(ManoError, match=r"models/MANO_LEFT\.pkl: MANO model not found; it should be the MANO_LEFT"):
        (tmp_path / "models").mkdir()
        load_model_data(tmp_path / "models", is_rhand=False)


def test_invalid_model_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "MANO_RIGHT.pkl"
    bad.write_bytes(b"<html>login required</html>")
    with pytest.raises(ManoError) as err:
        load_model_data(bad)
    assert _one_line(err).startswith(f"{bad}: not a MANO model (unreadable")
    incomplete = {k: v for k, v in _fake_model().items() if k != "J_regressor"}
    bad.write_bytes(pickle.dumps(incomplete))
    with pytest.raises(ManoError, match=r"not a MANO model \(missing J_regressor\); it should be the MANO_RIGHT"):
        load_model_data(bad)
    with pytest.raises(SystemExit) as exit_:  # how the CLI reports it
        with fail_on_user_error("run"):
            load_model_data(bad)
    assert exit_.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_model_file_with_chumpy_arrays_loads_without_chumpy(monkeypatch, tmp_path):
    """The official files pickle some arrays as chumpy.ch.Ch objects; reading them must not need chumpy."""
    package, fake = types.ModuleType("chumpy"), types.ModuleType("chumpy.ch")

    class Ch:  # pickles like chumpy's Ch: class chumpy.ch.Ch, state {'x': array, ...}
        pass

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    fake.Ch = Ch
    package.ch = fake
    monkeypatch.setitem(sys.modules, "chumpy", package)
    monkeypatch.setitem(sys.modules, "chumpy.ch", fake)
    model = _fake_model()
    shapedirs = Ch()
    shapedirs.__dict__.update(x=model["shapedirs"], _dirty_vars=set())
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(pickle.dumps({**model, "shapedirs": shapedirs}, protocol=2))
    monkeypatch.setitem(sys.modules, "chumpy", None)  # chumpy is not importable while the file is read
    monkeypatch.delitem(sys.modules, "chumpy.ch")
    data = load_model_data(path)
    np.testing.assert_array_equal(data["shapedirs"], model["shapedirs"])


def test_mano_outputs_match_the_open_hand_contract(tmp_path):
    pytest.importorskip("smplx")
    model = _fake_model()
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(pickle.dumps(model))
    hand = load_mano(path)
    rng = np.random.default_rng(1)
    pose = rng.normal(0.0, 0.3, (2, 3, 48))
    betas = rng.normal(0.0, 1.0, 10)
    transl = rng.normal(0.0, 0.1, (2, 3, 3))
    state = hand.forward(pose, betas, transl)
    assert state.vertices.shape == (2, 3, V, 3) and state.joints.shape == (2, 3, 21, 3)
    assert state.bone_transforms.shape == (2, 3, 16, 4, 4)
    v, j, bones = state.vertices[1, 2], state.joints[1, 2], state.bone_transforms[1, 2]
    # rigid skinning in the fake model: a vertex is its bone's transform applied to its rest offset
    shaped = model["v_template"] + model["shapedirs"] @ betas
    rest_joints = model["J_regressor"] @ shaped
    bone = np.arange(V) % 16
    expected = np.einsum("vij,vj->vi", bones[bone, :3, :3], shaped - rest_joints[bone]) + bones[bone, :3, 3]
    np.testing.assert_allclose(v, expected, atol=1e-6)  # smplx stores the model's arrays as float32
    # keypoints in MANO keypoint order: wrist, finger joints from the bones, tips from the tip vertices
    np.testing.assert_allclose(j[0], bones[0, :3, 3])
    for finger, bone_ids in FINGER_BONES.items():
        kps = FINGER_KEYPOINTS[finger]
        for k, b in enumerate(bone_ids):
            np.testing.assert_allclose(j[kps[k]], bones[b, :3, 3])
        np.testing.assert_allclose(j[kps[3]], v[TIP_VERTICES[finger]])
    # the global pose: rotation about the wrist joint, then transl
    np.testing.assert_allclose(bones[0, :3, :3], so3.exp(pose[1, 2, :3]), atol=1e-9)
    np.testing.assert_allclose(bones[0, :3, 3], rest_joints[0] + transl[1, 2], atol=1e-6)
