"""Scripted manipulation motions: approach, grasp, manipulate (pick_place | pour | push), release, retreat.

World frame: metres, z up, the table top at z = 0. During the manipulation the object moves rigidly with the
hand (hand pose = object pose @ hand_in_object), so the hand-object relation is exactly the synthesized grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoaero.geometry import se3, so3
from egoaero.synth.grasp import Grasp

MOTIONS: tuple[str, ...] = ("pick_place", "pour", "push")

# Fractions of the clip: approach | close | manipulate | release | retreat.
_PHASES = (0.22, 0.10, 0.46, 0.10, 0.12)
PHASE_NAMES: tuple[str, ...] = ("approach", "grasp", "manipulate", "release", "retreat")


@dataclass(frozen=True)
class MotionPlan:
    """Per-frame ground truth of a scripted demo (world frame, metres).

    object_poses: (T,4,4) object-to-world.  hand_poses: (T,4,4) hand-to-world.
    hand_rotvecs: (T,16,3) bone-local axis-angle, radians.  phase: (T,) int index into PHASE_NAMES.
    grasped: (T,) bool, the object moves with the hand.  rotation_deg: total object rotation of the clip.
    """

    object_poses: np.ndarray
    hand_poses: np.ndarray
    hand_rotvecs: np.ndarray
    phase: np.ndarray
    grasped: np.ndarray
    rotation_deg: float


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk time scaling of s in [0,1] (zero velocity and acceleration at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def _about_point(rotation: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(4,4) rotation by `rotation` (3,3) about a world point (3,)."""
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = point - rotation @ point
    return t


def _manipulation(motion: str, u: np.ndarray, obj0: np.ndarray, grasp_centre: np.ndarray,
                  rng: np.random.Generator, hard: bool, travel: np.ndarray) -> tuple[np.ndarray, float]:
    """Object poses (N,4,4) for manipulation progress u (N,) in [0,1], starting at obj0 (4,4)."""
    n = len(u)
    poses = np.tile(obj0, (n, 1, 1))
    if motion == "pick_place":
        lift = rng.uniform(0.08, 0.13)
        yaw = np.deg2rad(rng.uniform(125, 150) if hard else rng.uniform(-35, 35)) * rng.choice([-1, 1])
        up = lift * (min_jerk(u / 0.3) - min_jerk((u - 0.7) / 0.3))
        move = min_jerk((u - 0.3) / 0.4)
        for i in range(n):
            rot = so3.exp(np.array([0.0, 0.0, yaw * move[i]]))
            t = _about_point(rot, grasp_centre)
            t[:3, 3] += travel * move[i] + np.array([0.0, 0.0, up[i]])
            poses[i] = t @ obj0
        return poses, float(abs(np.rad2deg(yaw)))
    if motion == "pour":
        lift = rng.uniform(0.10, 0.14)
        tilt = np.deg2rad(rng.uniform(130, 160) if hard else rng.uniform(80, 110))
        axis = np.array([1.0, rng.uniform(-0.3, 0.3), 0.0])
        axis /= np.linalg.norm(axis)
        up = lift * (min_jerk(u / 0.25) - min_jerk((u - 0.85) / 0.15))
        turn = min_jerk((u - 0.25) / 0.3) - min_jerk((u - 0.6) / 0.25)
        for i in range(n):
            centre = grasp_centre + np.array([0.0, 0.0, up[i]])
            t = _about_point(so3.exp(axis * tilt * turn[i]), centre)
            t[:3, 3] += np.array([0.0, 0.0, up[i]]) + 0.3 * travel * min_jerk(u[i])
            poses[i] = t @ obj0
        return poses, float(np.rad2deg(tilt))
    if motion == "push":
        yaw = np.deg2rad(rng.uniform(125, 150) if hard else rng.uniform(15, 40)) * rng.choice([-1, 1])
        move = min_jerk(u)
        for i in range(n):
            t = _about_point(so3.exp(np.array([0.0, 0.0, yaw * move[i]])), grasp_centre)
            t[:3, 3] += travel * move[i]
            poses[i] = t @ obj0
        return poses, float(abs(np.rad2deg(yaw)))
    raise KeyError(f"unknown motion '{motion}'; built-in motions: {', '.join(MOTIONS)}")


def plan_motion(motion: str, frames: int, obj0: np.ndarray, grasp: Grasp, travel: np.ndarray,
                rng: np.random.Generator, hard: bool) -> MotionPlan:
    """Script a whole demo of `frames` frames for an object starting at obj0 (4,4 object-to-world).

    travel: (3,) world displacement of the object over the manipulation (z ignored: it ends on the table).
    """
    if frames < 10:
        raise ValueError(f"a synthetic demo needs at least 10 frames, got {frames}")
    bounds = np.round(np.cumsum((0.0,) + _PHASES) * (frames - 1)).astype(int)
    t = np.arange(frames)
    phase = np.clip(np.searchsorted(bounds[1:], t, side="right"), 0, len(_PHASES) - 1)
    progress = np.zeros(frames)
    for p in range(len(_PHASES)):
        a, b = bounds[p], bounds[p + 1]
        sel = phase == p
        progress[sel] = (t[sel] - a) / max(b - a, 1)
    travel = np.array([travel[0], travel[1], 0.0])
    grasp_centre = se3.transform_points(obj0 @ grasp.hand_in_object, np.array([[0.08, 0.0, -0.03]]))[0]
    manip = phase == 2
    object_poses = np.tile(obj0, (frames, 1, 1))
    object_poses[manip], rotation = _manipulation(motion, progress[manip], obj0, grasp_centre, rng, hard, travel)
    object_poses[phase > 2] = object_poses[manip][-1]
    hand_at = object_poses @ grasp.hand_in_object

    # Approach from behind-above the grasp, rotated a little; retreat mirrors it from the final grasp.
    def offset(pose: np.ndarray) -> np.ndarray:
        back = pose.copy()
        back[:3, 3] += pose[:3, 2] * 0.14 + np.array([0.0, 0.0, 0.06])
        back[:3, :3] = so3.exp(np.array([0.0, 0.0, rng.uniform(-0.3, 0.3)])) @ back[:3, :3]
        return back

    start, finish = offset(hand_at[0]), offset(hand_at[-1])
    hand_poses = hand_at.copy()
    s_app = min_jerk(progress[phase == 0])
    hand_poses[phase == 0] = se3.interpolate(np.repeat(start[None], len(s_app), 0),
                                             np.repeat(hand_at[0][None], len(s_app), 0), s_app)
    s_ret = min_jerk(progress[phase == 4])
    hand_poses[phase == 4] = se3.interpolate(np.repeat(hand_at[-1][None], len(s_ret), 0),
                                             np.repeat(finish[None], len(s_ret), 0), s_ret)
    closure = np.zeros(frames)
    closure[phase == 1] = min_jerk(progress[phase == 1])
    closure[(phase == 2)] = 1.0
    closure[phase == 3] = 1.0 - min_jerk(progress[phase == 3])
    rotvecs = (1 - closure)[:, None, None] * grasp.open_rotvecs + closure[:, None, None] * grasp.closed_rotvecs
    return MotionPlan(object_poses=object_poses, hand_poses=hand_poses, hand_rotvecs=rotvecs, phase=phase,
                      grasped=manip.copy(), rotation_deg=rotation)
