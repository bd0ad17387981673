import numpy as np
import pytest

from egoaero.geometry import se3, so3
from egoaero.metrics import object_metrics
from egoaero.metrics.object import add_distances, adds_distances, auc_voc

MAX_D = 0.1
KEYS = {"rot_err_deg_mean", "trans_err_mm_mean", "add_auc", "adds_auc", "add_mean_mm", "adds_mean_mm"}


def _sequence(n=40, seed=0):
    rng = np.random.default_rng(seed)
    gt = se3.make_pose(so3.random_rotation(rng, (n,)), rng.normal([0, 0, 0.6], 0.05, (n, 3)))
    # A box-like cloud of model points, 5 x 8 x 12 cm.
    model = rng.uniform(-1, 1, (500, 3)) * np.array([0.025, 0.04, 0.06])
    return gt, model


def test_identical_poses_score_zero_and_full_auc():
    gt, model = _sequence()
    m = object_metrics(gt, gt, model, valid=None, auc_max_distance=MAX_D)
    assert set(m) == KEYS
    assert m["rot_err_deg_mean"] == pytest.approx(0.0, abs=1e-6)
    assert m["trans_err_mm_mean"] == 0.0
    assert m["add_mean_mm"] == pytest.approx(0.0, abs=1e-12)
    assert m["adds_mean_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["add_auc"] == pytest.approx(100.0, abs=1e-9)
    assert m["adds_auc"] == pytest.approx(100.0, abs=1e-9)


def test_constant_translation_offset():
    gt, model = _sequence()
    n = gt.shape[0]
    pred = gt.copy()
    pred[:, :3, 3] += np.array([0.0, 0.01, 0.0])  # 10 mm along camera y
    m = object_metrics(pred, gt, model, valid=None, auc_max_distance=MAX_D)
    assert m["trans_err_mm_mean"] == pytest.approx(10.0, abs=1e-9)
    assert m["add_mean_mm"] == pytest.approx(10.0, abs=1e-9)
    assert m["adds_mean_mm"] <= 10.0 + 1e-9
    assert m["rot_err_deg_mean"] == pytest.approx(0.0, abs=1e-6)
    # VOC-AP of n frames all at d: the first step is at precision 1/n.
    d = 0.01
    expected = 100.0 * (d / n + (MAX_D - d)) / MAX_D
    assert m["add_auc"] == pytest.approx(expected, abs=1e-9)
    assert expected == pytest.approx(90.25, abs=1e-12)


def test_rotation_of_five_degrees():
    gt, model = _sequence()
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    R = so3.exp(np.deg2rad(5.0) * axis)
    pred = gt.copy()
    pred[:, :3, :3] = gt[:, :3, :3] @ R
    m = object_metrics(pred, gt, model, valid=None, auc_max_distance=MAX_D)
    assert m["rot_err_deg_mean"] == pytest.approx(5.0, abs=1e-9)
    assert m["trans_err_mm_mean"] == pytest.approx(0.0, abs=1e-12)
    # ADD of a rotation about the object origin: mean of 2 |p| sin(2.5 deg) |sin(angle to axis)|.
    radial = np.linalg.norm(np.cross(model, axis), axis=1)
    expected_add = 1000.0 * np.mean(2.0 * radial * np.sin(np.deg2rad(2.5)))
    assert m["add_mean_mm"] == pytest.approx(expected_add, rel=1e-9)
    assert m["adds_mean_mm"] < m["add_mean_mm"]


def test_auc_known_values():
    assert auc_voc(np.array([0.01, 0.02, np.inf, 0.2]), max_distance=0.1) == pytest.approx(47.5, abs=1e-9)
    assert auc_voc(np.zeros(5), max_distance=0.1) == pytest.approx(100.0)
    assert auc_voc(np.full(3, 0.1), max_distance=0.1) == 0.0
    assert auc_voc(np.array([np.nan, 0.05]), max_distance=0.1) == pytest.approx(50.0)
    # Right-endpoint precision: steps (0, 0.05] at 1 and (0.05, 0.1] at 1, so a
    # frame at 0 and a frame at 5 cm score 100 (the YCB-Video discretization).
    assert auc_voc(np.array([0.0, 0.05]), max_distance=0.1) == pytest.approx(100.0)
    expected = 100.0 * (0.01 * 0.5 + 0.09) / 0.1
    assert auc_voc(np.array([0.01, 0.05]), max_distance=0.1) == pytest.approx(expected)


def test_missing_frames_fail_auc_but_not_means():
    gt, model = _sequence(n=10)
    pred = gt.copy()
    pred[:, :3, 3] += np.array([0.02, 0.0, 0.0])
    pred[3] = np.nan
    valid = np.ones(10, dtype=bool)
    valid[7] = False
    m = object_metrics(pred, gt, model, valid=valid, auc_max_distance=MAX_D)
    assert m["add_mean_mm"] == pytest.approx(20.0, abs=1e-9)
    assert m["trans_err_mm_mean"] == pytest.approx(20.0, abs=1e-9)
    # 8 of 10 frames at 2 cm: precision steps 1/10 .. 8/10.
    expected = 100.0 * (0.02 * 0.1 + 0.08 * 0.8) / MAX_D
    assert m["add_auc"] == pytest.approx(expected, abs=1e-9)
    none = object_metrics(pred, gt, model, valid=np.zeros(10, dtype=bool), auc_max_distance=MAX_D)
    assert none["add_auc"] == 0.0 and none["add_mean_mm"] is None and none["rot_err_deg_mean"] is None


def test_adds_of_symmetric_object_ignores_symmetry_rotation():
    # A ring of points symmetric under 90 degree turns about z: ADD-S is zero, ADD is not.
    angles = np.arange(0, 360, 15) * np.pi / 180
    model = np.stack([0.05 * np.cos(angles), 0.05 * np.sin(angles), np.zeros_like(angles)], axis=1)
    gt = se3.make_pose(np.eye(3)[None], np.array([[0.0, 0.0, 0.5]]))
    pred = gt.copy()
    pred[0, :3, :3] = so3.exp(np.array([0.0, 0.0, np.pi / 2]))
    assert adds_distances(pred, gt, model)[0] == pytest.approx(0.0, abs=1e-12)
    assert add_distances(pred, gt, model)[0] == pytest.approx(0.05 * np.sqrt(2.0), rel=1e-12)


def test_rejects_bad_input():
    gt, model = _sequence(n=3)
    with pytest.raises(ValueError):
        object_metrics(gt[:2], gt, model, valid=None, auc_max_distance=MAX_D)
    bad = gt.copy()
    bad[0] = np.nan
    with pytest.raises(ValueError):
        object_metrics(gt, bad, model, valid=None, auc_max_distance=MAX_D)
