"""EgoAeroTrack-v1 on a hand-made task: a box on the table, the hand holding still above it (physx_cpu, no
renderer)."""

import json

import numpy as np
import pytest
import torch
from conftest import T, write_still_task

from egoaero.robot.config import EnvConfig
from egoaero.robot.task import TASK_FORMAT


def _env(task, **kw):
    from egoaero.robot.env import make_env

    return make_env(task, EnvConfig(), **kw)


@pytest.fixture(scope="module")
def task(tmp_path_factory):
    return write_still_task(tmp_path_factory.mktemp("task") / "still")


def test_replay_tracks_the_still_reference_and_rewards_are_terms_in_0_1(task):
    env = _env(task, reward_mode="dense")
    u = env.unwrapped
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (14,)
    np.testing.assert_allclose(u.obj.pose.p[0, :2].numpy(), [0.15, 0.0], atol=0.0051)  # position noise 5 mm
    for _ in range(T - 1):
        obs, rew, term, trunc, info = env.step(u.reference_action(u.frame + 1))
    assert bool(info["success"]) and not bool(info["fail"])
    assert float(info["fingertip_error"]) < 0.01 and float(info["object_position_error"]) < 0.01
    for k, v in info["reward_terms"].items():
        assert 0.0 <= float(v) <= 1.0, k
    assert float(info["reward_terms"]["finger"]) > 0.9
    env.close()


def test_observation_stages_and_seeded_resets(task):
    a = _env(task, stage="tracking")
    b = _env(task, stage="residual")
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    # object pose (3 + 6D rotation), velocity, 3 future object references, shape code, tip distances, tip forces
    extra = 9 + 6 + 3 * 9 + 128 + 5 + 5
    assert ob.shape[-1] - oa.shape[-1] == extra
    again, _ = a.reset(seed=3)
    assert torch.equal(oa, again)
    a.close()
    b.close()


def test_early_termination_when_the_object_reference_jumps(tmp_path):
    task = write_still_task(tmp_path / "jump", object_jump=0.2)
    env = _env(task, stage="residual")
    u = env.unwrapped
    env.reset(seed=0)
    for step in range(1, T):
        _, _, term, _, info = env.step(u.reference_action(u.frame + 1))
        if bool(term):
            break
    assert bool(info["fail"]) and step == 5
    env.close()
    # without early termination (evaluation), and in stage I, which answers for the hand alone, the episode goes on
    for relaxed in (_env(task, stage="residual", early_termination=False), _env(task, stage="tracking")):
        relaxed.reset(seed=0)
        for _ in range(6):
            _, _, term, _, info = relaxed.step(relaxed.unwrapped.reference_action(relaxed.unwrapped.frame + 1))
        assert not bool(term) and not bool(info["fail"])
        relaxed.close()


def test_a_directory_without_a_task_fails_naming_the_file(tmp_path):
    from egoaero.io import SequenceError
    from egoaero.io.task import read_task

    with pytest.raises(SequenceError, match="task.json"):
        read_task(tmp_path)


def test_an_unusable_task_is_refused_with_its_reason(tmp_path):
    from egoaero.io import SequenceError
    from egoaero.io.task import read_task

    (tmp_path / "task.json").write_text(json.dumps({"format": TASK_FORMAT, "frames": 3, "usable": False,
                                                    "reason": "no object mesh"}))
    with pytest.raises(SequenceError, match="unusable: no object mesh"):
        read_task(tmp_path)


def test_fingertip_forces_match_maniskills_pairwise_query(task):
    from mani_skill.utils.structs.pose import Pose

    env = _env(task, stage="residual")
    u = env.unwrapped
    env.reset(seed=0)
    tips = u.robot_keypoints()[0, :5]
    # the box dropped onto the index and middle fingers rests on them for a few steps before it slides off
    centre = (tips[1] + tips[2]) / 2 + torch.tensor([0.0, 0.0, 0.035])
    u.obj.set_pose(Pose.create_from_pq(centre[None], torch.tensor([[1.0, 0, 0, 0]])))
    for _ in range(2):
        _, _, _, _, info = env.step(u.reference_action(u.frame + 1))
    forces = info["fingertip_force"][0]
    expected = torch.stack([torch.linalg.norm(u.scene.get_pairwise_contact_forces(link, u.obj), dim=-1)[0]
                            for link in u._distal_links])
    assert float(forces.max()) > 0.1
    torch.testing.assert_close(forces, expected.float(), rtol=1e-5, atol=1e-6)
    env.close()


def test_the_cpu_drive_path_sets_the_targets_maniskills_controller_would(task):
    """The CPU fast path writes the action and its feed-forward velocity to the PhysX joints directly: the joints
    read back exactly what ManiSkill's own pd_joint_pos controller path sets."""
    env = _env(task)
    u = env.unwrapped
    env.reset(seed=0)
    first = u.reference_action(u.frame + 1)
    env.step(first)
    action = first + 0.01 * torch.arange(first.shape[1], dtype=torch.float32)
    env.step(action)
    joints = u._action_joints
    fast = torch.cat([j.drive_target.reshape(-1) for j in joints])
    velocity = torch.cat([j.drive_velocity_target.reshape(-1) for j in joints])
    np.testing.assert_allclose(fast.numpy(), action[0].numpy(), atol=1e-6)
    np.testing.assert_allclose(velocity.numpy(), ((action - first) * u._control_freq)[0].numpy(), atol=1e-4)
    u.agent.set_action(action)  # ManiSkill's controller path, for comparison
    ref = torch.cat([j.drive_target.reshape(-1) for j in joints])
    np.testing.assert_allclose(fast.numpy(), ref.numpy(), atol=1e-6)
    env.close()


@pytest.mark.parametrize("stage", ["tracking", "residual"])
def test_the_cpu_flat_observation_is_maniskills_flattened_state(task, stage):
    """On CPU the observation's entries stay numpy until one concatenate: the vector is exactly the one ManiSkill's
    flatten_state_dict makes of the same entries as tensors, and obs_mode=state_dict still gives tensors."""
    from mani_skill.utils.common import flatten_state_dict

    env = _env(task, stage=stage)
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    for _ in range(3):
        obs, _, _, _, info = env.step(u.reference_action(u.frame + 1))
    raw = u.get_obs(info, unflattened=True)
    assert any(isinstance(v, np.ndarray) for v in raw["extra"].values())
    as_tensors = {"agent": raw["agent"], "extra": {k: torch.from_numpy(np.array(v)) for k, v in raw["extra"].items()}}
    assert obs.dtype == torch.float32 and torch.equal(obs, flatten_state_dict(as_tensors, use_torch=True))
    first, _ = env.reset(seed=0)
    env.close()
    named = _env(task, stage=stage, obs_mode="state_dict")
    state, _ = named.reset(seed=0)
    assert all(isinstance(v, torch.Tensor) for v in state["extra"].values())
    assert torch.equal(flatten_state_dict(state, use_torch=True), first)
    named.close()
