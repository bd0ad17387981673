"""A hand-made EgoAeroTrack task: a box on the table, the hand holding still above it, the articulation mounted at a
turned root frame."""

import json

import numpy as np
import trimesh

from egoaero.robot.hand import palm_frames, robot_hand
from egoaero.robot.task import TASK_FORMAT

T = 20
SPEC = robot_hand("inspire_right")


def write_still_task(root, object_jump: float = 0.0):
    tree = SPEC.tree
    names = tree.driven
    q = np.zeros((T, len(names)))
    root_idx = [names.index(n) for n in SPEC.root_joints]
    q[:, root_idx[2]] = 0.15  # the hand 15 cm above the table, fingers level (along -y), clear of the box
    q[:, root_idx[3]] = np.pi / 2
    links = list(SPEC.palm_links) + list(SPEC.tip_links) + list(SPEC.keypoint_links)
    # the articulation mounted at a root frame turned 30 deg about z: the env must place it there
    mount = np.eye(4)
    c, s_ = np.cos(np.pi / 6), np.sin(np.pi / 6)
    mount[:2, :2] = [[c, -s_], [s_, c]]
    mount[:3, 3] = [0.02, -0.01, 0.0]
    p = tree.forward(q, links)[:, :, :3, 3] @ mount[:3, :3].T + mount[:3, 3]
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
             hand_valid=np.ones(T, bool), robot_qpos=q, robot_base_poses=mount @ tree.forward(q, [SPEC.base_link])[:, 0],
             contact_window=np.zeros(T, bool), grasp=np.zeros(T, bool), finger_contact=np.zeros((T, 5), bool))
    from egoaero.robot.retarget import hand_offset

    header = {"format": TASK_FORMAT, "frames": T, "fps": 30.0, "reference": "reference.npz",
              "robot": {"hand": SPEC.name, "agent_uid": SPEC.agent_uid, "joint_names": list(names),
                        "palm_to_base": hand_offset(SPEC)[0].tolist(), "root_frame": mount.tolist()},
              "object": {"visual": "object_visual.obj", "collision": ["collision/part_000.obj"],
                         "volume_m3": 0.05 ** 3, "mass_kg": 0.05, "static_friction": 1.0, "dynamic_friction": 0.8,
                         "restitution": 0.0}}
    (root / "task.json").write_text(json.dumps(header))
    return root
