"""Stage `retarget`: the contact-optimized human hand to the robot hand (egoaero.robot.retarget).

Input: contact_opt/demo.npz + demo.json (the table-frame demo; with contact.enabled=false it is the assembled demo
unchanged); with robot.retarget.grasp also contact_opt/contact_report.npz and the object mesh the demo names: the
fingers in contact (egoaero.robot.task.finger_contact) get fingertip targets pressed into the object
(egoaero.robot.grasp), and a demo without a mesh or object poses is retargeted to the human hand alone.
Outputs (egoaero.pipeline.outputs): RETARGET_REFERENCE, the robot reference trajectory (driven joint positions in
URDF order and their names, the root and finger joints apart, the base-link poses, valid and in-range flags);
RETARGET_REPORT, robot and human fingertips and keypoints row by row (the metrics contract's retarget block);
RETARGET_HEADER, the robot hand, its URDF and ManiSkill agent, the hand-to-robot offset and the solver settings.
A demo without any valid hand frame gets only the header, with usable: false and the reason.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from egoaero.config import build_section
from egoaero.demo.assemble import Demo
from egoaero.geometry.surface import SurfaceSamples
from egoaero.io import atomic_save_npz, atomic_write_json
from egoaero.io.demo import read_demo
from egoaero.pipeline import outputs
from egoaero.pipeline.stage import Stage, StageContext
from egoaero.robot.config import RobotConfig
from egoaero.robot.grasp import SURFACE_SAMPLES, GraspTargets, grasp_targets
from egoaero.robot.hand import FINGERTIP_HUMAN, robot_hand
from egoaero.robot.retarget import hand_offset, retarget
from egoaero.robot.task import finger_contact


def robot_config(params: dict[str, Any]) -> RobotConfig:
    """The `robot` section of params as a RobotConfig (every key required, types checked)."""
    return build_section(RobotConfig, params, "robot")


def _grasp_targets(ctx: StageContext, demo: Demo, cfg: RobotConfig) -> GraspTargets | None:
    """The pressed fingertip targets of the fingers in contact, or None when robot.retarget.grasp is off or without
    a mesh, an object pose or a contact report."""
    if not cfg.retarget.grasp:
        return None
    mesh = demo.header.get("object_mesh")
    report = ctx.run.root / outputs.CONTACT_REPORT
    if not mesh or not (ctx.run.root / mesh).is_file() or not report.is_file() or not demo.object_valid.any():
        return None
    gaps = np.load(report)["gaps_after"]
    t = cfg.task
    contact = finger_contact(gaps, demo.hand_valid, t.contact_tolerance, t.contact_bridge, t.min_contact_frames)
    surface = SurfaceSamples.from_mesh(trimesh.load(ctx.run.root / mesh, force="mesh"), SURFACE_SAMPLES,
                                       np.random.default_rng(0))
    return grasp_targets(demo.hand_joints[:, list(FINGERTIP_HUMAN)], contact, demo.object_poses, demo.object_valid,
                         surface, cfg.retarget.contact_squeeze)


def _retarget(ctx: StageContext) -> dict[str, Any]:
    cfg = robot_config(ctx.params)
    demo = read_demo(ctx.need(outputs.CONTACT_DEMO), ctx.run.root / outputs.CONTACT_DEMO_HEADER)
    side = str(demo.header.get("hand", "right"))
    spec = robot_hand(f"inspire_{side}" if cfg.hand == "auto" else cfg.hand)
    if not demo.hand_valid.any():
        # A recording without a hand (depth only, or the estimator never found it) has nothing to retarget: said
        # in the header and on stdout; no reference is written, so build_task marks its task unusable.
        why = "the demo has no frame with a valid hand: nothing to retarget"
        print(f"retarget: {why}")
        atomic_write_json(ctx.output(outputs.RETARGET_HEADER), {"robot_hand": spec.name, "usable": False,
                                                                "reason": why, "source": outputs.CONTACT_DEMO})
        return {"frames": len(demo.hand_joints), "robot_hand": spec.name, "valid_frames": 0, "skipped": why}
    grasp = _grasp_targets(ctx, demo, cfg)
    res = retarget(demo.hand_joints, demo.hand_valid, spec, cfg.retarget, grasp)
    names = list(res.joint_names)
    root = [names.index(n) for n in spec.root_joints]
    fingers = [names.index(n) for n in spec.finger_joints]
    atomic_save_npz(ctx.output(outputs.RETARGET_REFERENCE), qpos=res.qpos, joint_names=np.array(names),
                    root_qpos=res.qpos[:, root], finger_qpos=res.qpos[:, fingers],
                    finger_joints=np.array(spec.finger_joints), base_poses=res.base_poses, valid=res.valid,
                    in_range=res.in_range)
    atomic_save_npz(ctx.output(outputs.RETARGET_REPORT), robot_tips=res.robot_tips, human_tips=res.human_tips,
                    robot_keypoints=res.robot_keypoints, human_keypoints=res.human_keypoints, valid=res.valid,
                    in_range=res.in_range)
    palm_to_base, _ = hand_offset(spec)
    tip = res.tip_errors()
    in_range_tip = tip[res.in_range]
    header = {
        "usable": True, "robot_hand": spec.name, "agent_uid": spec.agent_uid, "urdf": str(spec.urdf), "fps": demo.header.get("fps"),
        "frames": len(res.qpos), "frame": "table", "joint_names": names, "root_joints": list(spec.root_joints),
        "wrist_joints_held_at_zero": list(spec.wrist_joints), "finger_joints": list(spec.finger_joints),
        "keypoints": {"robot": list(spec.tip_links) + list(spec.keypoint_links),
                      "human_mano_joints": [4, 8, 12, 16, 20] + list(spec.keypoint_human)},
        # the fixed hand-to-robot offset: the robot base link in the palm frame placed on the human's
        "palm_to_base": palm_to_base.tolist(),
        # where the articulation is mounted (table frame): the root joints are relative to it
        "root_frame": res.root_frame.tolist(),
        "settings": {k: getattr(cfg.retarget, k) for k in cfg.retarget.__dataclass_fields__},
        "source": outputs.CONTACT_DEMO,
    }
    atomic_write_json(ctx.output(outputs.RETARGET_HEADER), header)
    return {"frames": len(res.qpos), "robot_hand": spec.name, "valid_frames": int(res.valid.sum()),
            "pressed_fingertip_frames": 0 if grasp is None else int(grasp.contact.sum()),
            "solve_seconds": round(res.seconds, 4),
            "tip_err_mm_median": round(1000 * float(np.nanmedian(tip)), 3),
            "tip_err_mm_median_in_range": round(1000 * float(np.nanmedian(in_range_tip)), 3)
            if np.isfinite(in_range_tip).any() else None,
            "in_range_share": round(float(res.in_range[res.valid].mean()), 4)}


RETARGET = Stage("retarget", _retarget)
