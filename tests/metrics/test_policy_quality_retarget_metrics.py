import dataclasses

import numpy as np
import pytest

from egoaero.geometry import se3, so3
from egoaero.metrics import (
    RolloutErrors,
    SuccessThresholds,
    policy_metrics,
    quality_metrics,
    retarget_metrics,
    rollout_errors,
)
from egoaero.metrics.policy import is_success

# The paper's defaults, passed explicitly as the project config does.
TAU = SuccessThresholds(rot_deg=30.0, trans_cm=3.0, joint_cm=8.0, fingertip_cm=6.0)


def _reference(n=30, seed=0):
    rng = np.random.default_rng(seed)
    obj = se3.make_pose(so3.random_rotation(rng, (n,)), rng.normal(0.0, 0.2, (n, 3)))
    joints = rng.normal(0.0, 0.1, (n, 21, 3))
    return obj, joints, joints[:, [4, 8, 12, 16, 20]]


def test_thresholds_have_no_defaults():
    with pytest.raises(TypeError):
        SuccessThresholds()  # type: ignore[call-arg]
    with pytest.raises(dataclasses.FrozenInstanceError):
        TAU.rot_deg = 10.0  # type: ignore[misc]


def test_rollout_errors_zero_and_known():
    obj, joints, tips = _reference()
    e = rollout_errors(obj, obj, joints, joints, tips, tips)
    assert (e.E_r, e.E_t, e.E_j, e.E_ft) == pytest.approx((0.0, 0.0, 0.0, 0.0), abs=1e-6)
    sim = obj.copy()
    sim[:, :3, :3] = obj[:, :3, :3] @ so3.exp(np.array([0.0, np.deg2rad(10.0), 0.0]))
    sim[:, :3, 3] += np.array([0.0, 0.0, 0.02])
    half = obj.shape[0] // 2
    jr = joints.copy()
    jr[:half] += np.array([0.05, 0.0, 0.0])  # 5 cm on half of the frames -> mean 2.5 cm
    tr = tips + np.array([0.0, 0.01, 0.0])
    e = rollout_errors(sim, obj, jr, joints, tr, tips)
    assert e.E_r == pytest.approx(10.0, abs=1e-9)
    assert e.E_t == pytest.approx(2.0, abs=1e-9)
    assert e.E_j == pytest.approx(2.5, abs=1e-9)
    assert e.E_ft == pytest.approx(1.0, abs=1e-9)


def test_success_is_strict_and_needs_all_four():
    assert is_success(RolloutErrors(29.9, 2.9, 7.9, 5.9), TAU)
    assert not is_success(RolloutErrors(30.0, 1.0, 1.0, 1.0), TAU)
    assert not is_success(RolloutErrors(1.0, 3.0, 1.0, 1.0), TAU)
    assert not is_success(RolloutErrors(1.0, 1.0, 8.5, 1.0), TAU)
    assert not is_success(RolloutErrors(1.0, 1.0, 1.0, 6.0), TAU)


def test_a_diverged_rollout_fails_and_its_record_is_json(tmp_path):
    # A simulation that blew up mid-rollout: non-finite keypoints from some frame on give NaN errors.
    from egoaero.io import atomic_write_json
    from egoaero.robot.evaluate import Rollout

    obj, joints, tips = _reference()
    jr = joints.copy()
    jr[20:] = np.nan
    e = rollout_errors(obj, obj, jr, joints, tips, tips)
    assert e.diverged and not np.isfinite(e.E_j) and not is_success(e, TAU)
    assert not RolloutErrors(1.0, 1.0, 1.0, 1.0).diverged
    rollout = Rollout(seed=3, errors=e, steps=29, seconds=0.1, object_poses=obj, keypoints=jr, frames=np.arange(30))
    record = rollout.record(TAU)
    assert record["diverged"] and record["E_j"] is None and record["E_r"] == pytest.approx(0.0, abs=1e-6)
    assert record["success"] is False
    atomic_write_json(tmp_path / "rollouts.json", {"rollouts": [record]})  # JSON has no NaN: must not raise
    m = policy_metrics([e, RolloutErrors(1.0, 1.0, 1.0, 1.0)], thresholds=TAU)
    assert m["n_success"] == 1 and m["E_j"] == pytest.approx(1.0)


def test_policy_aggregates_over_successful_rollouts():
    rollouts = [
        RolloutErrors(10.0, 1.0, 2.0, 1.0),  # success
        RolloutErrors(20.0, 2.0, 4.0, 3.0),  # success
        RolloutErrors(50.0, 0.5, 1.0, 1.0),  # rotation fails
        RolloutErrors(5.0, 9.0, 1.0, 1.0),  # translation fails
    ]
    m = policy_metrics(rollouts, thresholds=TAU)
    assert m == {
        "E_r": pytest.approx(15.0),
        "E_t": pytest.approx(1.5),
        "E_j": pytest.approx(3.0),
        "E_ft": pytest.approx(2.0),
        "SR": pytest.approx(50.0),
        "n_rollouts": 4,
        "n_success": 2,
    }
    failed = policy_metrics(rollouts[2:], thresholds=TAU)
    assert failed["SR"] == 0.0 and failed["n_success"] == 0
    assert all(failed[k] is None for k in ("E_r", "E_t", "E_j", "E_ft"))
    with pytest.raises(ValueError):
        policy_metrics([], thresholds=TAU)


def test_quality_pass_through_and_validation():
    assert quality_metrics({"decision": "repairable", "score": 0.5, "extra": 1}) == {
        "decision": "repairable",
        "score": 0.5,
    }
    assert quality_metrics({"decision": "accept", "score": 1}) == {"decision": "accept", "score": 1.0}
    for bad in (
        {"decision": "maybe", "score": 0.5},
        {"decision": "accept", "score": 1.5},
        {"decision": "accept", "score": float("nan")},
        {"decision": "accept", "score": True},
        {"score": 0.5},
    ):
        with pytest.raises(ValueError):
            quality_metrics(bad)


def test_retarget_medians():
    _, joints, tips = _reference()
    m = retarget_metrics(tips, tips, joints, joints)
    assert m == {"tip_err_mm_median": 0.0, "keypoint_err_mm_median": 0.0}
    n = tips.shape[0]
    robot_tips = tips.copy()
    robot_tips[:, :3] += np.array([0.004, 0.0, 0.0])  # 3 of 5 tips 4 mm off, 2 exact
    robot_joints = joints + np.array([0.0, 0.0, 0.001]) * np.arange(1, n + 1)[:, None, None]
    m = retarget_metrics(robot_tips, tips, robot_joints, joints)
    assert m["tip_err_mm_median"] == pytest.approx(4.0, abs=1e-9)
    expected = 1000.0 * np.median(np.arange(1, n + 1) * 0.001)
    assert m["keypoint_err_mm_median"] == pytest.approx(expected, abs=1e-9)
    valid = np.zeros(n, bool)
    valid[:3] = True
    m = retarget_metrics(robot_tips, tips, robot_joints, joints, valid=valid)
    assert m["keypoint_err_mm_median"] == pytest.approx(2.0, abs=1e-9)
