from dataclasses import replace

import numpy as np
import pytest

from egoaero.config import ConfigError, build
from egoaero.contact.config import ContactConfig, WindowConfig
from egoaero.contact.optimize import optimize_contacts
from egoaero.contact.rollback import clip_norm, penetration_pushback
from egoaero.contact.regions import joint_chain_weights, joint_fingers, select_opposing
import _contact_scene as _scene

T = 30
CFG = ContactConfig(window=WindowConfig(max_distance=0.1))


def _run(height: float, cfg: ContactConfig = CFG, drift: float = 0.0):
    verts, joints = _scene.hovering_hand(T, height, drift)
    poses = _scene.object_poses(T)
    valid = np.ones(T, bool)
    res = optimize_contacts(verts, joints, valid, poses, valid, _scene.regions(), _scene.surface(), cfg)
    return verts, joints, poses, res


def test_select_opposing_is_the_nearest_non_thumb_pad():
    d = np.array([[-0.01, 0.004, 0.002, 0.003, 0.01],
                  [0.0, np.nan, 0.02, 0.001, np.nan],
                  [np.nan] * 5])
    assert select_opposing(d).tolist() == [2, 3, 1]


def test_floating_hand_is_pulled_to_contact_within_bounds():
    verts, joints, poses, res = _run(0.008)
    r = res.report
    assert r["grasp"].sum() == T - 12  # the 6-frame transitions at both ends are not grasp frames
    before, after = r["gaps_before"], r["gaps_after"]
    rows = np.flatnonzero(r["grasp"])
    opp = r["opposing_finger"][rows]
    assert (np.abs(after[rows, opp]) < 0.002).all()
    assert (after[rows, opp] < before[rows, opp] - 0.004).all()
    whole = r["translation"] + r["pushback"]
    assert np.linalg.norm(whole, axis=1).max() <= CFG.max_translation + 1e-9
    np.testing.assert_allclose(r["wrist_after"] - r["wrist_before"], whole, atol=1e-12)


def test_finger_offsets_follow_per_frame_articulation_error():
    # The paper smooths the whole-hand translation only: a hand estimator's articulation error changes from frame
    # to frame, and so must the local offsets that put the thumb back on the surface.
    verts, joints = _scene.hovering_hand(T, 0.004)
    reg = _scene.regions()
    lift = np.where(np.arange(T) % 2 == 1, 0.006, 0.0)  # the thumb 6 mm higher on every other frame
    verts = verts + (reg.chain_weight * (reg.finger == 0))[None, :, None] * np.array([0, 0, 1.0]) * lift[:, None, None]
    joints = joints + (joint_chain_weights(joints) * (joint_fingers() == 0))[..., None] * np.array([0, 0, 1.0]) \
        * lift[:, None, None]
    valid = np.ones(T, bool)
    rows = None
    for window, expect in ((9, False), (1, True)):
        res = optimize_contacts(verts.astype(np.float32), joints, valid, _scene.object_poses(T), valid,
                                _scene.regions(), _scene.surface(), replace(CFG, finger_smoothing_window=window))
        r = res.report
        rows = np.flatnonzero(r["grasp"]) if rows is None else rows
        # the thumb starts 4-10.5 mm off; this block's thumb pulp settles within about 2 mm of it
        assert ((np.abs(r["gaps_after"][rows, 0]) < 0.0025).all()) == expect, window


def test_whole_hand_translation_is_clipped_to_34_mm():
    cfg = replace(CFG, max_finger_offset=0.001, region_weights=(0.0, 1.0, 0.0))
    verts, joints, poses, res = _run(0.06, cfg)
    r = res.report
    assert r["active"].any()
    assert np.linalg.norm(r["translation_raw"], axis=1).max() == pytest.approx(0.034, abs=1e-9)
    shift = np.linalg.norm(r["wrist_after"] - r["wrist_before"], axis=1)
    assert shift.max() <= 0.034 + 1e-9 and shift.max() > 0.03


def test_finger_offsets_bounded_by_chain_weights_and_palm_rigid():
    verts, joints, poses, res = _run(0.03)
    r = res.report
    reg = _scene.regions()
    whole = (r["translation"] + r["pushback"])[:, None]
    local = res.hand_vertices.astype(float) - verts.astype(float) - whole
    assert np.linalg.norm(local, axis=-1).max() <= CFG.max_finger_offset + 1e-6
    assert np.linalg.norm(local, axis=-1).max() > 0.005  # the fingers did move on their own
    palm = reg.finger < 0
    np.testing.assert_allclose(local[:, palm], 0.0, atol=1e-6)  # float32 vertices
    # distal vertices move more than proximal ones of the same finger (alpha grows toward the tip)
    act = np.flatnonzero(r["grasp"])[0]
    f = int(r["opposing_finger"][act])
    sel = reg.finger == f
    mag = np.linalg.norm(local[act, sel], axis=-1)
    alpha = reg.chain_weight[sel]
    assert mag[alpha > 0.8].min() > mag[alpha < 0.2].max()
    # joints follow the same weights: the wrist and the finger bases only translate with the hand
    jl = res.hand_joints - joints - whole
    base = [0, 1, 5, 9, 13, 17]
    np.testing.assert_allclose(jl[:, base], 0.0, atol=1e-12)
    assert np.linalg.norm(jl[act, [4, 8, 12, 16, 20][f]]) > 0.005
    # fingers that are neither the thumb nor opposing move only with the whole hand
    others = [g for g in range(1, 5) if g != f]
    np.testing.assert_allclose(local[act][np.isin(reg.finger, others)], 0.0, atol=1e-6)


def test_joint_chain_weights():
    _, joints = _scene.hovering_hand(1, 0.01)
    w = joint_chain_weights(joints)
    jf = joint_fingers()
    assert w[0, 0] == 0 and (w[0, [4, 8, 12, 16, 20]] == 1).all() and (w[0, [1, 5, 9, 13, 17]] == 0).all()
    assert ((w[0, 1:] >= 0) & (w[0, 1:] <= 1)).all() and jf[0] == -1 and jf[8] == 1


def test_penetration_pushback_formula_and_bound():
    cfg = ContactConfig()
    n = np.tile([0.0, 0.0, 1.0], (1, 4, 1))
    s = np.array([[-0.001, -0.004, -0.006, np.inf]])  # epsilon 2 mm: the last two penetrate, depths 2 and 4 mm
    np.testing.assert_allclose(penetration_pushback(s, n, cfg), [[0.0, 0.0, 0.003]])
    deep = np.array([[-0.05, -0.05, 0.0, 0.0]])
    assert np.linalg.norm(penetration_pushback(deep, n, cfg)) == pytest.approx(0.008)
    assert (penetration_pushback(np.full((1, 4), 0.01), n, cfg) == 0).all()
    np.testing.assert_allclose(np.linalg.norm(clip_norm(np.array([[0.1, 0, 0]]), 0.034), axis=1), 0.034)


def test_penetrating_hand_is_pushed_back():
    verts, joints, poses, res = _run(-0.006)
    r = res.report
    act = r["active"]
    assert r["penetration_before"][act].min() > 0.005
    push = np.linalg.norm(r["pushback"], axis=1)
    assert push.max() <= 0.008 + 1e-12 and push[r["grasp"]].min() > 0.0
    assert (r["pushback"][r["grasp"], 2] > 0).all()  # out of the block, along its top normal
    core = r["grasp"]
    assert r["penetration_after"][core].max() <= r["penetration_before"][core].max()


def test_object_poses_untouched_and_frames_outside_the_window_bit_identical():
    cfg = replace(CFG, window=WindowConfig(max_distance=0.1, frame_ranges=(5, 25)))
    verts, joints, poses, res = _run(0.008, cfg)
    assert (poses == _scene.object_poses(T)).all()
    out = ~res.report["active"]
    assert out[:5].all() and out[25:].all()
    assert np.array_equal(res.hand_vertices[out], verts[out]) and np.array_equal(res.hand_joints[out], joints[out])
    assert res.hand_vertices.dtype == np.float32


def test_disabled_measures_only():
    verts, joints, poses, res = _run(0.008, replace(CFG, enabled=False))
    r = res.report
    assert np.array_equal(res.hand_vertices, verts) and np.array_equal(res.hand_joints, joints)
    np.testing.assert_array_equal(r["gaps_after"], r["gaps_before"])
    np.testing.assert_array_equal(r["wrist_after"], r["wrist_before"])
    np.testing.assert_array_equal(r["penetration_after"], r["penetration_before"])
    assert r["active"].any() and not np.abs(r["translation"]).any()


def test_deterministic():
    a = _run(0.01, drift=0.001)[3]
    b = _run(0.01, drift=0.001)[3]
    assert np.array_equal(a.hand_vertices, b.hand_vertices)
    for key in a.report:
        np.testing.assert_array_equal(a.report[key], b.report[key])


def test_no_valid_frames():
    verts, joints = _scene.hovering_hand(4, 0.01)
    res = optimize_contacts(verts, joints, np.zeros(4, bool), _scene.object_poses(4), np.ones(4, bool),
                            _scene.regions(), _scene.surface(), CFG)
    assert not res.report["active"].any() and np.isnan(res.report["gaps_before"]).all()
    assert np.array_equal(res.hand_vertices, verts)


@pytest.mark.parametrize("key,value", [("max_rotation_deg", 5.0), ("smoothing_window", 8), ("finger_smoothing_window", 4),
                                       ("max_translation", -0.01), ("region_weights", [1.0, 1.0])])
def test_bad_config_is_one_error_naming_the_key(key, value):
    import yaml
    from pathlib import Path

    conf = yaml.safe_load((Path(__file__).resolve().parents[2] / "conf/contact/default.yaml").read_text())
    assert build(ContactConfig, conf, "contact") == ContactConfig()  # conf/ and the dataclass agree
    conf[key] = value
    with pytest.raises(ConfigError, match=key):
        build(ContactConfig, conf, "contact")
    del conf[key]
    with pytest.raises(ConfigError, match=f"contact.{key} is missing"):
        build(ContactConfig, conf, "contact")
