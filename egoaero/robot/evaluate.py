"""Policy evaluation in the task's simulation (the paper's appendix "Definitions of Evaluation Metrics").

Each rollout starts from a seeded reset (object pose noise and friction drawn by the env) and runs the whole
reference without early termination; per rollout E_r, E_t, E_j (the robot keypoints against the corresponding
human joints: fingertips, thumb MCP/IP, finger PIPs) and E_ft (fingertips) are averaged over its frames
(egoaero.metrics.policy). The policies are egoaero.policy.policies'.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from egoaero.metrics.policy import (
    RolloutErrors,
    SuccessThresholds,
    is_success,
    rollout_errors,
)
from egoaero.policy.policies import Policy
from egoaero.robot.video import frame_rgb


@dataclass(frozen=True)
class Rollout:
    """One rollout: seed, errors (degrees / centimetres), steps and its simulated trajectory.

    object_poses: (S,4,4) simulated object-to-table; keypoints: (S,K,3) robot keypoints (tips first), table frame;
    frames: (S,) the reference frame of each state.
    """

    seed: int
    errors: RolloutErrors
    steps: int
    seconds: float
    object_poses: np.ndarray
    keypoints: np.ndarray
    frames: np.ndarray

    def record(self, thresholds: SuccessThresholds) -> dict:
        """The rollout's JSON record: seed, the four errors (null where the simulation diverged: PhysX can blow
        up in a deep interpenetration, and such a rollout is a failure like any other), diverged, success, steps,
        seconds."""
        return {"seed": self.seed, **self.errors.finite_dict(), "diverged": self.errors.diverged,
                "success": is_success(self.errors, thresholds), "steps": self.steps,
                "seconds": round(self.seconds, 3)}


def run_rollout(env, policy: Policy, seed: int, video: list[np.ndarray] | None = None) -> Rollout:
    """Reset with `seed` (the scene rebuilt: the rollout depends on its seed alone), step the policy through the
    reference, score the trajectory against the reference.
    With `video` (an env made to render, egoaero.robot.video.rendering_env) each state's picture is appended to it."""
    u = env.unwrapped
    # A fresh scene per rollout: physx_cpu keeps state across plain resets (demo_box: seed 3's replay diverged
    # after seeds 0-2 in the same scene, not alone), so a rollout would depend on the ones before it.
    obs, info = env.reset(seed=seed, options={"reconfigure": True})
    poses, kps, frames = [], [], []

    def record(ev: dict) -> None:
        """The state's measurements from the env's own per-step evaluation (its info), not a second one."""
        poses.append(ev["object_matrix"][0].cpu().numpy())
        kps.append(ev["keypoints"][0].cpu().numpy())
        frames.append(int(ev["frame"][0]))
        if video is not None:
            video.append(frame_rgb(env.render()))

    record(info)
    t0 = time.perf_counter()
    steps = 0
    for _ in range(u.ref.T - 1):
        obs, _, term, trunc, info = env.step(policy.act(u, obs))
        steps += 1
        record(info)
        if bool(term.any() or trunc.any()):
            break
    seconds = time.perf_counter() - t0
    f = np.asarray(frames)
    P, K = np.asarray(poses, float), np.asarray(kps, float)
    obj_ref = u.ref.numpy.object_R[f], u.ref.numpy.object_pos[f]
    ref_T = np.tile(np.eye(4), (len(f), 1, 1))
    ref_T[:, :3, :3], ref_T[:, :3, 3] = obj_ref
    human = u.ref.numpy.keypoints[f]
    errors = rollout_errors(P, ref_T, K, human, K[:, :5], human[:, :5])
    return Rollout(seed=seed, errors=errors, steps=steps, seconds=seconds, object_poses=P.astype(np.float32),
                   keypoints=K.astype(np.float32), frames=f)
