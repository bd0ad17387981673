import copy

import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core.trajectory import PoseTrajectory3D

from egoaero.geometry import se3, so3
from egoaero.metrics import camera_metrics
from egoaero.metrics.camera import ate_errors_m, rpe_translation_errors_m


def _smooth_trajectory(n: int, rng: np.random.Generator) -> np.ndarray:
    """Camera-to-world poses of a head-like motion: a few dm of sway, tens of degrees of turning."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    freq = rng.uniform(0.5, 2.0, (1, 3))
    phase = rng.uniform(0.0, 2 * np.pi, (1, 3))
    pos = 0.3 * np.sin(2 * np.pi * freq * t + phase) + np.array([0.0, 0.0, 1.5])
    rotvec = 0.5 * np.sin(2 * np.pi * freq[:, ::-1] * t + phase[:, ::-1])
    return se3.make_pose(so3.exp(rotvec), pos)


def _noisy_estimate(ref: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = ref.shape[0]
    # Drifting, jittery estimate in its own world frame (so alignment matters).
    drift = np.cumsum(rng.normal(0.0, 0.002, (n, 6)), axis=0) + rng.normal(0.0, 0.003, (n, 6))
    est = se3.exp(drift) @ ref
    world = se3.exp(np.array([0.5, -0.2, 0.1, 0.3, -0.2, 0.8]))
    return world @ est


def _evo(ref: np.ndarray, est: np.ndarray) -> tuple[float, float]:
    stamps = np.arange(ref.shape[0], dtype=float)
    traj_ref = PoseTrajectory3D(poses_se3=list(ref), timestamps=stamps)
    traj_est = PoseTrajectory3D(poses_se3=list(est), timestamps=stamps)
    rpe = evo_metrics.RPE(
        evo_metrics.PoseRelation.translation_part, delta=1, delta_unit=evo_metrics.Unit.frames
    )
    rpe.process_data((traj_ref, traj_est))
    aligned = copy.deepcopy(traj_est)
    aligned.align(traj_ref, correct_scale=False)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((traj_ref, aligned))
    return (
        ape.get_statistic(evo_metrics.StatisticsType.rmse),
        rpe.get_statistic(evo_metrics.StatisticsType.rmse),
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_evo(seed):
    rng = np.random.default_rng(seed)
    ref = _smooth_trajectory(200, rng)
    est = _noisy_estimate(ref, rng)
    ate_evo, rpe_evo = _evo(ref, est)
    m = camera_metrics(est, ref)
    assert set(m) == {"ate_rmse_mm", "rpe_trans_rmse_mm"}
    assert abs(m["ate_rmse_mm"] / 1000.0 - ate_evo) < 1e-6
    assert abs(m["rpe_trans_rmse_mm"] / 1000.0 - rpe_evo) < 1e-6
    assert ate_evo > 1e-3 and rpe_evo > 1e-3  # the check is not vacuous


def test_matches_evo_with_non_orthonormal_reference():
    rng = np.random.default_rng(3)
    ref = _smooth_trajectory(100, rng)
    # Rotations as stored in datasets: orthonormal to a few digits only.
    ref[:, :3, :3] += rng.normal(0.0, 3e-3, (100, 3, 3))
    est = _noisy_estimate(ref, rng)
    ate_evo, rpe_evo = _evo(ref, est)
    m = camera_metrics(est, ref)
    assert abs(m["ate_rmse_mm"] / 1000.0 - ate_evo) < 1e-6
    assert abs(m["rpe_trans_rmse_mm"] / 1000.0 - rpe_evo) < 1e-6
    # The case discriminates: inverting with np.linalg.inv would not match evo.
    i = np.arange(99)
    inv = np.linalg.inv
    E = inv(inv(ref[i]) @ ref[i + 1]) @ (inv(est[i]) @ est[i + 1])
    rpe_inv = np.sqrt(np.mean(np.sum(E[:, :3, 3] ** 2, axis=1)))
    assert abs(rpe_inv - rpe_evo) > 2e-6


def test_identical_and_rigidly_moved_trajectories_score_zero():
    rng = np.random.default_rng(4)
    ref = _smooth_trajectory(50, rng)
    m = camera_metrics(ref, ref)
    assert m["ate_rmse_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["rpe_trans_rmse_mm"] == pytest.approx(0.0, abs=1e-9)
    moved = se3.exp(np.array([1.0, 2.0, 3.0, 0.4, 0.5, 0.6])) @ ref
    m = camera_metrics(moved, ref)
    assert m["ate_rmse_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["rpe_trans_rmse_mm"] == pytest.approx(0.0, abs=1e-9)


def test_known_values():
    # Reference in the x-z plane; the estimate is off along y by +-5 mm in a
    # pattern uncorrelated with x, z and the mean, so the optimal alignment is
    # the identity and every frame stays 5 mm off.
    x = np.array([0.0, 0.1, 0.2, 0.3])
    z = np.array([0.0, 0.1, 0.0, 0.1])
    ref = se3.make_pose(np.broadcast_to(np.eye(3), (4, 3, 3)), np.stack([x, np.zeros(4), z], axis=1))
    est = ref.copy()
    est[:, 1, 3] += 0.005 * np.array([1.0, -1.0, -1.0, 1.0])
    np.testing.assert_allclose(ate_errors_m(est, ref), np.full(4, 0.005), atol=1e-12)
    # Relative motions are off by the change of the offset: 1 cm, 0, 1 cm.
    np.testing.assert_allclose(rpe_translation_errors_m(est, ref), [0.01, 0.0, 0.01], atol=1e-12)
    np.testing.assert_allclose(rpe_translation_errors_m(est, ref, delta=2), [0.01], atol=1e-12)
    m = camera_metrics(est, ref)
    assert m["ate_rmse_mm"] == pytest.approx(5.0, abs=1e-9)
    assert m["rpe_trans_rmse_mm"] == pytest.approx(1000.0 * np.sqrt(2e-4 / 3.0), abs=1e-9)
    with pytest.raises(ValueError):
        camera_metrics(est[:1], ref[:1])
