"""Stage `build_task`: one self-contained simulation task directory per demo (egoaero.robot.task).

Inputs: contact_opt/demo.npz + demo.json and contact_report.npz, retarget/reference.npz + retarget.json,
reconstruct_object/object.obj, collision/ and mesh_stats.json. Output: build_task/ (task.json, object_visual.obj,
collision/part_*.obj, reference.npz); the directory is the task, loadable without the run around it. A demo that
cannot become a task (no hand to retarget, no reconstructed mesh, no object pose) gets a task.json with
usable: false and the reason, and nothing else.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from egoaero.io import atomic_save_npz, atomic_write_json
from egoaero.io.demo import read_demo
from egoaero.pipeline import outputs
from egoaero.pipeline.retarget import robot_config
from egoaero.pipeline.stage import Stage, StageContext
from egoaero.robot.hand import robot_hand
from egoaero.robot.task import TASK_FORMAT, frame_windows, task_reference


def _unusable(ctx: StageContext, frames: int, why: str) -> dict[str, Any]:
    """A task that cannot be simulated: task.json says so and why; nothing else is written."""
    print(f"build_task: {why}; the task is marked unusable")
    atomic_write_json(ctx.output(outputs.TASK_HEADER), {"format": TASK_FORMAT, "frames": frames, "usable": False,
                                                       "reason": why})
    return {"frames": frames, "skipped": why}


def _build_task(ctx: StageContext) -> dict[str, Any]:
    cfg = robot_config(ctx.params)
    demo = read_demo(ctx.need(outputs.CONTACT_DEMO),
                     ctx.run.root / outputs.CONTACT_DEMO_HEADER)
    frames = int(len(demo.hand_joints))
    header = json.loads(ctx.need(outputs.RETARGET_HEADER).read_text())
    if not header.get("usable", True):
        return _unusable(ctx, frames, f"retarget: {header.get('reason')}")
    stats = json.loads(ctx.need(outputs.OBJECT_MESH_STATS).read_text())
    mesh = ctx.run.root / outputs.OBJECT_MESH
    collision = ctx.run.root / outputs.OBJECT_COLLISION_DIR
    parts = sorted(collision.glob("part_*.obj")) if collision.is_dir() else []
    if not mesh.is_file() or not parts:
        return _unusable(ctx, frames, f"reconstruct_object wrote no object mesh and collision parts "
                                      f"({stats.get('reason', 'see its mesh_stats.json')})")
    if not demo.object_valid.any():
        return _unusable(ctx, frames, "the demo has no frame with an object pose")
    report = np.load(ctx.need(outputs.CONTACT_REPORT))
    ref = np.load(ctx.need(outputs.RETARGET_REFERENCE))
    spec = robot_hand(header["robot_hand"])

    reference = task_reference(demo.hand_joints, demo.hand_valid, demo.object_poses, demo.object_valid,
                               ref["qpos"], ref["base_poses"], report["active"], report["grasp"],
                               report["gaps_after"], cfg.task.contact_tolerance, spec,
                               cfg.task.contact_bridge, cfg.task.min_contact_frames)
    out = ctx.output(outputs.TASK_REFERENCE).parent
    shutil.copyfile(mesh, out / "object_visual.obj")
    (out / "collision").mkdir()
    for p in parts:
        shutil.copyfile(p, out / "collision" / p.name)
    atomic_save_npz(ctx.output(outputs.TASK_REFERENCE), **reference)
    volume = float(stats["final"]["volume_m3"])
    coacd = json.loads((collision / "params.json").read_text()) if (collision / "params.json").is_file() else None
    task = {
        "format": TASK_FORMAT, "usable": True, "frames": frames, "fps": demo.header.get("fps"),
        "frame": "table (z up, table top at z = 0), metres, radians",
        "robot": {"hand": spec.name, "agent_uid": spec.agent_uid, "urdf": str(spec.urdf),
                  "joint_names": header["joint_names"], "root_joints": list(spec.root_joints),
                  "finger_joints": list(spec.finger_joints), "palm_to_base": header["palm_to_base"],
                  "root_frame": header["root_frame"],
                  "tip_links": list(spec.tip_links), "keypoint_links": list(spec.tip_links) + list(spec.keypoint_links),
                  "keypoint_human_mano_joints": header["keypoints"]["human_mano_joints"]},
        "object": {"visual": "object_visual.obj", "collision": [f"collision/{p.name}" for p in parts],
                   "coacd": coacd, "volume_m3": volume, "mass_kg": cfg.object.mass(volume),
                   "density_kg_m3": cfg.object.density, "static_friction": cfg.object.static_friction,
                   "dynamic_friction": cfg.object.dynamic_friction, "restitution": cfg.object.restitution,
                   "watertight": bool(stats["final"].get("watertight", False))},
        "contact_windows": frame_windows(reference["contact_window"]),
        "grasp_windows": frame_windows(reference["grasp"]),
        "reference": "reference.npz",
        "source": {"demo": outputs.CONTACT_DEMO, "retarget": outputs.RETARGET_REFERENCE,
                   "quality": demo.header.get("quality")},
    }
    atomic_write_json(ctx.output(outputs.TASK_HEADER), task)
    return {"frames": task["frames"], "collision_parts": len(parts), "mass_kg": round(task["object"]["mass_kg"], 4),
            "contact_windows": len(task["contact_windows"])}


BUILD_TASK = Stage("build_task", _build_task)


def task_directory(ctx: StageContext) -> tuple[Path, dict[str, Any]]:
    """build_task's task directory and its header; a missing task is one SequenceError naming it."""
    header = ctx.need(outputs.TASK_HEADER)
    return ctx.run.root / outputs.TASK_DIR, json.loads(header.read_text())
