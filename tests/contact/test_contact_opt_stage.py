from pathlib import Path

import numpy as np

import _contact_scene as scene
from egoaero.config import compose
from egoaero.demo.assemble import FORMAT, Demo
from egoaero.io import RunLayout
from egoaero.io.demo import read_demo, write_demo
from egoaero.pipeline import outputs
from egoaero.pipeline.contact_opt import CONTACT_OPT
from egoaero.pipeline.stage import StageContext

T = 20


def _run_dir(tmp_path: Path, object_valid: bool = True) -> Path:
    run = tmp_path / "run"
    (run / "reconstruct_object").mkdir(parents=True)
    scene.BLOCK.export(run / outputs.OBJECT_MESH)
    verts, joints = scene.hovering_hand(T, 0.008)
    r = scene.regions()
    demo = Demo(hand_vertices=verts, hand_joints=joints, hand_valid=np.ones(T, bool),
                hand_interpolated=np.zeros(T, bool), hand_faces=np.zeros((1, 3), np.int64),
                hand_label=scene._HAND.regions.label, hand_finger=r.finger, hand_chain_weight=r.chain_weight,
                object_poses=scene.object_poses(T), object_valid=np.full(T, object_valid),
                camera_poses=np.tile(np.eye(4), (T, 1, 1)), table_from_world=np.eye(4),
                header={"format": FORMAT, "frames": T, "object_mesh": outputs.OBJECT_MESH})
    (run / "assemble").mkdir()
    write_demo(run / outputs.DEMO, run / outputs.DEMO_HEADER, demo)
    return run


def _stage(run: Path, *overrides: str) -> dict:
    params = compose(["contact.window.max_distance=0.1", *overrides])
    return CONTACT_OPT(StageContext(sequence=run, run=RunLayout(run), params=params))


def test_stage_moves_only_the_hand(tmp_path):
    run = _run_dir(tmp_path)
    record = _stage(run)
    assert record["active_frames"] == T and "skipped" not in record
    before = read_demo(run / outputs.DEMO)
    after = read_demo(run / outputs.CONTACT_DEMO)
    for name in Demo.ARRAYS:
        if name not in ("hand_vertices", "hand_joints"):
            assert np.array_equal(getattr(before, name), getattr(after, name)), name
    assert not np.array_equal(before.hand_vertices, after.hand_vertices)
    assert after.header["contact_optimization"]["applied"] is True
    with np.load(run / outputs.CONTACT_REPORT) as rep:
        assert set(outputs.CONTACT_REPORT_KEYS) <= set(rep.files)
        assert np.linalg.norm(rep["wrist_after"] - rep["wrist_before"], axis=1).max() <= 0.034 + 1e-9


def test_stage_disabled_writes_the_demo_unchanged(tmp_path):
    run = _run_dir(tmp_path)
    record = _stage(run, "contact.enabled=false")
    assert "skipped" in record
    before, after = read_demo(run / outputs.DEMO), read_demo(run / outputs.CONTACT_DEMO)
    assert np.array_equal(before.hand_vertices, after.hand_vertices)
    with np.load(run / outputs.CONTACT_REPORT) as rep:
        np.testing.assert_array_equal(rep["gaps_after"], rep["gaps_before"])
        assert rep["grasp"].any()


def test_stage_without_object_frames_passes_the_demo_through(tmp_path):
    run = _run_dir(tmp_path, object_valid=False)
    record = _stage(run)
    assert record["skipped"] == "no frame has both a hand and an object pose"
    before, after = read_demo(run / outputs.DEMO), read_demo(run / outputs.CONTACT_DEMO)
    assert np.array_equal(before.hand_joints, after.hand_joints)
