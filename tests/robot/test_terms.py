"""egoaero.robot.terms: the env's per-step arithmetic gives the same numbers on numpy (the CPU env) and on torch
(the batched GPU env), keeps float32, and means what it says on hand-checked cases."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from egoaero.robot.config import RewardConfig
from egoaero.robot.terms import (
    Measured,
    Reference,
    non_contact_penetration,
    observation_extra,
    reward_terms,
    rotation_distance,
    six_d,
    tracking_errors,
)

T, N, K, D, A, F = 12, 3, 11, 14, 14, 3


def _rotations(rng, n):
    return Rotation.random(n, random_state=rng).as_matrix().astype(np.float32)


def _reference(rng) -> Reference:
    obj_R, wrist_R = _rotations(rng, T), _rotations(rng, T)
    obj_p, wrist_p = rng.normal(size=(T, 3)).astype(np.float32), rng.normal(size=(T, 3)).astype(np.float32)
    kp = rng.normal(size=(T, K, 3)).astype(np.float32)
    contact = rng.random((T, 5)) < 0.5
    contact[0] = False  # a frame without any finger in contact
    return Reference(object_pos=obj_p, object_R=obj_R, object_vel=rng.normal(size=(T, 3)).astype(np.float32),
                     wrist_pos=wrist_p, wrist_R=wrist_R, wrist_vel=rng.normal(size=(T, 3)).astype(np.float32),
                     keypoints=kp, tips=kp[:, :5], robot_qpos=rng.normal(size=(T, D)).astype(np.float32),
                     finger_contact=contact, contact_weight=contact.astype(np.float32),
                     wrist_code=np.concatenate([wrist_p, six_d(wrist_R)], -1),
                     object_code=np.concatenate([obj_p, six_d(obj_R)], -1),
                     phase=(np.arange(T, dtype=np.float32) / (T - 1))[:, None])


def _measured(rng) -> Measured:
    obj = np.tile(np.eye(4, dtype=np.float32), (N, 1, 1))
    obj[:, :3, :3], obj[:, :3, 3] = _rotations(rng, N), rng.normal(size=(N, 3))
    sd = rng.normal(0, 0.01, (N, K)).astype(np.float32)
    sd[0, 3] = np.inf  # a keypoint far from the surface
    return Measured(frame=np.array([0, 5, T - 1]), object_matrix=obj,
                    keypoints=rng.normal(size=(N, K, 3)).astype(np.float32),
                    palm_position=rng.normal(size=(N, 3)).astype(np.float32), palm_rotation=_rotations(rng, N),
                    keypoint_distance=sd, fingertip_force=rng.random((N, 5)).astype(np.float32))


def _torch(x):
    if isinstance(x, dict):
        return {k: _torch(v) for k, v in x.items()}
    if isinstance(x, (Reference, Measured)):
        return type(x)(**{k: _torch(v) for k, v in vars(x).items()})
    return torch.as_tensor(x) if isinstance(x, np.ndarray) else x


def _same(a, b):
    assert isinstance(a, np.ndarray) and isinstance(b, torch.Tensor)
    assert a.dtype == b.numpy().dtype, (a.dtype, b.dtype)
    np.testing.assert_allclose(a, b.numpy(), rtol=1e-5, atol=1e-6)


def test_numpy_and_torch_give_the_same_terms():
    rng = np.random.default_rng(0)
    ref, m = _reference(rng), _measured(rng)
    action, last, residual = (rng.normal(0, 0.1, (N, A)).astype(np.float32) for _ in range(3))
    palm_v, power = rng.normal(size=(N, 3)).astype(np.float32), rng.random(N).astype(np.float32)
    obj_v = rng.normal(size=(N, 3)).astype(np.float32)
    state = {"object_velocity": rng.normal(size=(N, 6)).astype(np.float32),
             "shape_code": rng.random(128).astype(np.float32)}
    ahead = np.arange(1, F + 1)[None]
    w = RewardConfig()
    for a, b in zip(tracking_errors(ref, m), tracking_errors(_torch(ref), _torch(m))):
        _same(a, b)
    finger = np.array([0, 1, 2, 3, 4, 0, 0, 1, 2, 3, 4])
    _same(non_contact_penetration(ref, m, finger), non_contact_penetration(_torch(ref), _torch(m), _torch(finger)))
    for stage_state in (None, state):
        got_np = observation_extra(ref, m, ahead, stage_state)
        got_t = observation_extra(_torch(ref), _torch(m), _torch(ahead), _torch(stage_state))
        assert got_np.keys() == got_t.keys()
        for k in got_np:
            _same(got_np[k], got_t[k])
    for extra in ((None, None), (obj_v, residual)):
        got_np = reward_terms(w, ref, m, action, last, palm_v, power, *extra)
        got_t = reward_terms(w, _torch(ref), _torch(m), *map(_torch, (action, last, palm_v, power, *extra)))
        assert got_np.keys() == got_t.keys()
        for k in got_np:
            _same(got_np[k], got_t[k])
            assert np.all((got_np[k] >= 0) & (got_np[k] <= max(1.0, w.w_wrist + w.w_finger + w.w_smooth))), k


def test_the_terms_mean_what_they_say():
    rng = np.random.default_rng(1)
    ref, m = _reference(rng), _measured(rng)
    turn = Rotation.from_rotvec([0.0, 0.0, 0.3]).as_matrix().astype(np.float32)
    np.testing.assert_allclose(rotation_distance(ref.object_R[:1], ref.object_R[:1] @ turn[None]), [0.3], atol=1e-3)
    # the future rows are held at the last frame
    fut = ref.future(ref.robot_qpos, m.frame, np.arange(1, F + 1)[None]).reshape(N, F, D)
    np.testing.assert_array_equal(fut[1], ref.robot_qpos[6:9])
    np.testing.assert_array_equal(fut[2], np.repeat(ref.robot_qpos[T - 1:], F, axis=0))
    # tracking the reference exactly: zero errors, r_finger and r_wrist (at the reference velocity) 1
    f = m.frame
    exact = Measured(f, np.tile(np.eye(4, dtype=np.float32), (N, 1, 1)), ref.keypoints[f], ref.wrist_pos[f],
                     ref.wrist_R[f], np.zeros((N, K), np.float32), np.zeros((N, 5), np.float32))
    exact.object_matrix[:, :3, :3], exact.object_matrix[:, :3, 3] = ref.object_R[f], ref.object_pos[f]
    pos, rot, tip = tracking_errors(ref, exact)
    np.testing.assert_allclose(np.concatenate([pos, rot, tip]), 0.0, atol=1e-3)
    a = np.zeros((N, A), np.float32)
    terms = reward_terms(RewardConfig(), ref, exact, a, a, ref.wrist_vel[f], np.zeros(N, np.float32),
                         ref.object_vel[f], None)
    for k in ("wrist", "finger", "smooth", "object", "residual"):
        np.testing.assert_allclose(terms[k], 1.0, atol=1e-3, err_msg=k)
    # no force at the fingertips: no contact reward; frame 0 has no finger in contact: the term is skipped
    assert np.all(terms["contact"] == 0.0)
    # a keypoint of a free finger 4 mm inside the object is a non-contact penetration; far keypoints are not
    sd = np.full((N, K), np.inf, np.float32)
    sd[0, 1] = -0.004
    hit = Measured(f, exact.object_matrix, exact.keypoints, exact.palm_position, exact.palm_rotation, sd)
    finger = np.arange(K) % 5
    assert non_contact_penetration(ref, hit, finger)[0] == pytest.approx(0.004)
    assert np.all(non_contact_penetration(ref, hit, finger)[1:] == 0.0)
