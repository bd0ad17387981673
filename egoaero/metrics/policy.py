"""Policy evaluation metrics (the paper's appendix "Definitions of Evaluation Metrics").

Per rollout, over its T frames matched with the reference frames:
E_r (degrees) mean geodesic object rotation error, E_t (cm) mean object
position error, E_j (cm) mean robot-vs-human joint position error over joints
and frames, E_ft (cm) the same over the 5 fingertips. A rollout succeeds when
all four are below their thresholds. Over rollouts: SR = successes / rollouts
in percent, and the four errors averaged over the successful rollouts only
(failed ones show in SR), as the paper's protocol reports them.

All positions are in the simulation world frame, metres on input.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from egoaero.geometry import se3, so3
from egoaero.metrics._checks import as_array, same_shape

CM_PER_M = 100.0


@dataclass(frozen=True)
class SuccessThresholds:
    """Success thresholds tau_r (degrees), tau_t, tau_j, tau_ft (centimetres)."""

    rot_deg: float
    trans_cm: float
    joint_cm: float
    fingertip_cm: float


@dataclass(frozen=True)
class RolloutErrors:
    """Errors of one rollout: E_r (degrees), E_t, E_j, E_ft (centimetres); NaN where the simulated state became
    non-finite (the simulation diverged), which never counts as a success."""

    E_r: float
    E_t: float
    E_j: float
    E_ft: float

    @property
    def diverged(self) -> bool:
        """Is any error non-finite (the simulated state blew up in some frame)?"""
        return not all(np.isfinite(list(asdict(self).values())))

    def finite_dict(self) -> dict[str, float | None]:
        """The four errors by name, None for a non-finite one (JSON has no NaN)."""
        return {k: (float(v) if np.isfinite(v) else None) for k, v in asdict(self).items()}


def _mean_distance_cm(a: np.ndarray, b: np.ndarray) -> float:
    return CM_PER_M * float(np.mean(np.linalg.norm(a - b, axis=-1)))


def rollout_errors(
    object_poses: np.ndarray,
    object_poses_ref: np.ndarray,
    joints_robot: np.ndarray,
    joints_human: np.ndarray,
    tips_robot: np.ndarray,
    tips_human: np.ndarray,
) -> RolloutErrors:
    """E_r, E_t, E_j, E_ft of one rollout.

    Args:
        object_poses: (T, 4, 4) simulated object-to-world poses, metres.
        object_poses_ref: (T, 4, 4) reference object-to-world poses, metres.
        joints_robot: (T, J, 3) robot hand joint positions, metres.
        joints_human: (T, J, 3) corresponding reference human joints, metres.
        tips_robot: (T, 5, 3) robot fingertip positions, metres.
        tips_human: (T, 5, 3) reference human fingertips, metres.

    Returns:
        :class:`RolloutErrors` in degrees and centimetres.
    """
    obj = as_array(object_poses, "object_poses", (None, 4, 4))
    ref = as_array(object_poses_ref, "object_poses_ref", (None, 4, 4))
    same_shape(obj, ref, "object_poses and object_poses_ref")
    jr = as_array(joints_robot, "joints_robot", (obj.shape[0], None, 3))
    jh = as_array(joints_human, "joints_human", (obj.shape[0], None, 3))
    same_shape(jr, jh, "joints_robot and joints_human")
    tr = as_array(tips_robot, "tips_robot", (obj.shape[0], 5, 3))
    th = as_array(tips_human, "tips_human", (obj.shape[0], 5, 3))
    if obj.shape[0] == 0 or jr.shape[1] == 0:
        raise ValueError("a rollout needs at least one frame and one joint")
    rot = so3.geodesic_distance(se3.rotation(obj), se3.rotation(ref))
    return RolloutErrors(
        E_r=float(np.rad2deg(rot).mean()),
        E_t=_mean_distance_cm(se3.translation(obj), se3.translation(ref)),
        E_j=_mean_distance_cm(jr, jh),
        E_ft=_mean_distance_cm(tr, th),
    )


def is_success(errors: RolloutErrors, thresholds: SuccessThresholds) -> bool:
    """All of E_r < tau_r, E_t < tau_t, E_j < tau_j, E_ft < tau_ft (strict)."""
    return bool(
        errors.E_r < thresholds.rot_deg
        and errors.E_t < thresholds.trans_cm
        and errors.E_j < thresholds.joint_cm
        and errors.E_ft < thresholds.fingertip_cm
    )


def policy_metrics(
    rollouts: Sequence[RolloutErrors], *, thresholds: SuccessThresholds
) -> dict[str, float | int | None]:
    """The contract's policy block over all evaluated rollouts.

    Args:
        rollouts: per-rollout errors (at least one).
        thresholds: success thresholds.

    Returns:
        E_r, E_t, E_j, E_ft (means over successful rollouts; None when none
        succeeded), SR (percent), n_rollouts, n_success.
    """
    if len(rollouts) == 0:
        raise ValueError("policy metrics need at least one rollout")
    ok = [r for r in rollouts if is_success(r, thresholds)]

    def mean(name: str) -> float | None:
        return float(np.mean([getattr(r, name) for r in ok])) if ok else None

    return {
        "E_r": mean("E_r"),
        "E_t": mean("E_t"),
        "E_j": mean("E_j"),
        "E_ft": mean("E_ft"),
        "SR": 100.0 * len(ok) / len(rollouts),
        "n_rollouts": len(rollouts),
        "n_success": len(ok),
    }
