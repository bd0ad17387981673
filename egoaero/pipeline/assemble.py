"""Stage `assemble`: one demo file in the table frame (egoaero.demo) from the hand, ego_motion, track_object and
reconstruct_object outputs. It is the interface contact optimization, quality assessment and retargeting read."""

from __future__ import annotations

from typing import Any

import numpy as np

from egoaero.config import build_section
from egoaero.demo.assemble import FORMAT, AssembleConfig, Demo, assemble
from egoaero.io import Sequence, SequenceError
from egoaero.io.demo import read_demo, write_demo
from egoaero.pipeline import outputs
from egoaero.pipeline.ego_motion import table_plane
from egoaero.pipeline.hand import corrected_hand
from egoaero.pipeline.stage import Stage, StageContext


def assemble_config(params: dict[str, Any]) -> AssembleConfig:
    return build_section(AssembleConfig, params, "assemble")


def _assemble(ctx: StageContext) -> dict[str, Any]:
    cfg = assemble_config(ctx.params)
    seq = Sequence.open(ctx.sequence)
    hand_vertices = np.load(ctx.need(outputs.HAND_VERTICES))
    hand_joints, hand_valid, hand_interpolated = corrected_hand(ctx, seq.num_frames)
    with np.load(ctx.run.root / outputs.HAND_MESH) as mesh:
        faces, label, finger, chain = (mesh[k] for k in ("faces", "label", "finger", "chain_weight"))
        hand_model = str(mesh["model"])
    camera = np.load(ctx.need(outputs.CAMERA_POSES))
    object_poses = np.load(ctx.need(outputs.OBJECT_POSES))
    object_valid = np.load(ctx.need(outputs.OBJECT_VALID)).astype(bool)
    T = seq.num_frames
    for name, a in (("camera", camera), ("object", object_poses)):
        if len(a) != T:
            raise SequenceError(ctx.run.root, f"the {name} output has {len(a)} frames; the sequence has {T}")
    plane = table_plane(ctx)
    W, verts, joints, obj, cam = assemble(hand_vertices, hand_joints, hand_valid, camera, object_poses,
                                          object_valid, plane, cfg)
    mesh_path = ctx.run.root / outputs.OBJECT_MESH
    header = {
        "format": FORMAT, "frames": T, "fps": seq.meta.fps, "units": "metres",
        "frame": "table: z up out of the table, origin under the object's initial position, x toward the person",
        "hand": seq.meta.hand, "hand_model": hand_model, "task": seq.meta.task,
        "object_mesh": outputs.OBJECT_MESH if mesh_path.is_file() else None,
        "object_collision": outputs.OBJECT_COLLISION_DIR if (ctx.run.root / outputs.OBJECT_COLLISION_DIR).is_dir()
        else None,
        "table_plane": "fitted" if plane is not None else "assumed (no plane found: the first camera's up)",
        "smoothing_frames": {"object": cfg.object_smoothing_frames, "hand_root": cfg.hand_smoothing_frames},
        "valid_frames": {"hand": int(hand_valid.sum()), "object": int(object_valid.sum())},
    }
    demo = Demo(hand_vertices=verts, hand_joints=joints, hand_valid=hand_valid, hand_interpolated=hand_interpolated,
                hand_faces=faces, hand_label=label, hand_finger=finger, hand_chain_weight=chain, object_poses=obj,
                object_valid=object_valid, camera_poses=cam, table_from_world=W, header=header)
    write_demo(ctx.output(outputs.DEMO), ctx.output(outputs.DEMO_HEADER), demo)
    return {"frames": T, "table_plane": plane is not None, **header["valid_frames"]}


ASSEMBLE = Stage("assemble", _assemble)


def load_assembled_demo(ctx: StageContext) -> Demo:
    """The assembled demo of the run, for the stages after assemble (a one-line error naming the file if absent)."""
    return read_demo(ctx.need(outputs.DEMO), ctx.run.root / outputs.DEMO_HEADER)
