"""EgoAeroTrack-v1 on a hand-made task: a box on the table, the hand holding still above it (physx_cpu, no
renderer)."""

import json

import numpy as np
import pytest
import torch
import trimesh

from egoaero.robot.config import EnvConfig
from egoaero.robot.hand import FINGERTIP_HUMAN, PALM_HUMAN, palm_frames, robot_hand
from egoaero.robot.task import TASK_FORMAT

T = 20
SPEC = robot_hand("inspire_right")


def _write_task(root, object_jump: float = 0.0):
    tree = SPEC.tree
    names = tree.driven
    q = np.zeros((T, len(names)))
    root_idx = [names.index(n) for n in SPEC.root_joints]
    q[:, root_idx[2]] = 0.15  # the hand 15 cm above the table, fingers level (along -y), clear of the box
    q[:, root_idx[3]] = np.pi / 2
    links = list(SPEC.palm_links) + list(SPEC.tip_links) + list(SPEC.keypoint_links)
    p = tree.forward(q, links)[:, :, :3, 3]
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    obj = np.tile(np.eye(4), (T, 1, 1))
    obj[:, :3, 3] = [0.15, 0.0, 0.025]
    obj[5:, 0, 3] += object_jump
    (root / "collision").mkdir(parents=True)
    box.export(root / "object_visual.obj")
    box.export(root / "collision" / "part_000.obj")
    keypoints = p[:, 5:]
    np.savez(root / "reference.npz", object_poses=obj, object_valid=np.ones(T, bool),
             wrist_poses=palm_frames(p[:, 0], p[:, 1:5]), human_tips=keypoints[:, :5], human_keypoints=keypoints,
             hand_valid=np.ones(T, bool), robot_qpos=q, robot_base_poses=tree.forward(q, [SPEC.base_link])[:, 0],
             contact_window=np.zeros(T, bool), grasp=np.zeros(T, bool), finger_contact=np.zeros((T, 5), bool))
    from egoaero.robot.retarget import hand_offset

    header = {"format": TASK_FORMAT, "frames": T, "fps": 30.0, "reference": "reference.npz",
              "robot": {"hand": SPEC.name, "agent_uid": SPEC.agent_uid, "joint_names": list(names),
                        "palm_to_base": hand_offset(SPEC)[0].tolist()},
              "object": {"visual": "object_visual.obj", "collision": ["collision/part_000.obj"],
                         "volume_m3": 0.05 ** 3, "mass_kg": 0.05, "static_friction": 1.0, "dynamic_friction": 0.8,
                         "restitution": 0.0}}
    (root / "task.json").write_text(json.dumps(header))
    return root


def _env(task, **kw):
    from egoaero.robot.env import make_env

    return make_env(task, EnvConfig(), **kw)


@pytest.fixture(scope="module")
def task(tmp_path_factory):
    return _write_task(tmp_path_factory.mktemp("task") / "still")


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
    task = _write_task(tmp_path / "jump", object_jump=0.2)
    env = _env(task)
    u = env.unwrapped
    env.reset(seed=0)
    for step in range(1, T):
        _, _, term, _, info = env.step(u.reference_action(u.frame + 1))
        if bool(term):
            break
    assert bool(info["fail"]) and step == 5
    env.close()
    relaxed = _env(task, early_termination=False)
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
