from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from egoaero.config import CONF_DIR, ConfigError, compose, section
from egoaero.geometry import se3, so3
from egoaero.io import HandEstimates, SequenceMeta, SequenceWriter
from egoaero.pipeline import outputs, run_sequence
from egoaero.pipeline.score import score

REPO = CONF_DIR.parent


def test_params_yaml_is_what_conf_composes_to():
    assert compose() == yaml.safe_load((REPO / "params.yaml").read_text())


def test_section_validation_names_the_key():
    params = compose()
    with pytest.raises(ConfigError, match="ingest.check_frames"):
        section({"ingest": {"check_frames": "yes"}}, "ingest", {"check_frames": bool})
    with pytest.raises(ConfigError, match="score"):
        section({}, "score", {"x": int})
    with pytest.raises(ConfigError, match="override"):
        compose(["synth.nonexistent_key=3"])
    assert section(params, "synth", {"fps": float})["fps"] == 30.0


@pytest.fixture()
def tiny(tmp_path):
    """A 6-frame sequence with gt, written through the real writer."""
    rng = np.random.default_rng(0)
    T = 6
    seq = tmp_path / "seq"
    K = np.array([[100.0, 0, 31.5], [0, 100.0, 23.5], [0, 0, 1]])
    obj = se3.make_pose(so3.exp(rng.normal(0, 0.5, (T, 3))), np.tile([0.0, 0.0, 0.6], (T, 1)))
    cams = se3.make_pose(so3.exp(rng.normal(0, 0.05, (T, 3))), rng.normal(0, 0.05, (T, 3)))
    joints = rng.normal(0, 0.05, (T, 21, 3)) + [0, 0, 0.5]
    with SequenceWriter(seq, SequenceMeta()) as w:
        w.write_K(K)
        for t in range(T):
            w.write_frame(f"{t:06d}", np.zeros((48, 64, 3), np.uint8), np.full((48, 64), 0.6))
        w.write_hand_estimates(HandEstimates(joints=joints + [0, 0, 0.03], valid=np.ones(T, bool)))
        w.write_gt("object_poses", obj)
        w.write_gt("camera_poses", cams)
        w.write_gt("hand_joints", joints)
        w.write_gt_mesh(trimesh.creation.box(extents=[0.06, 0.04, 0.1]))
    return seq, obj, cams, joints


def _write_outputs(run: Path, obj, cams, joints_before, joints_after):
    for rel, arr in [(outputs.OBJECT_POSES, obj), (outputs.CAMERA_POSES, cams),
                     (outputs.HAND_JOINTS_BEFORE, joints_before), (outputs.HAND_JOINTS_AFTER, joints_after)]:
        (run / rel).parent.mkdir(parents=True, exist_ok=True)
        np.save(run / rel, arr)


def test_score_is_zero_for_perfect_outputs_in_another_canonical_frame(tiny, tmp_path):
    seq, obj, cams, joints = tiny
    run = tmp_path / "run"
    run_sequence(seq, run, compose(), until="ingest", log=lambda s: None)
    # the tracker's canonical frame is arbitrary: pred = gt @ C for a fixed C
    C = se3.make_pose(so3.exp(np.array([0.3, -0.2, 1.0])), np.array([0.01, 0.02, -0.03]))
    _write_outputs(run, obj @ C, cams, joints + [0, 0, 0.03], joints)
    m = score(seq, run, compose())
    assert m["object"]["rot_err_deg_mean"] == pytest.approx(0.0, abs=1e-6)
    assert m["object"]["trans_err_mm_mean"] == pytest.approx(0.0, abs=1e-6)
    assert m["object"]["adds_auc"] == pytest.approx(100.0, abs=1e-6)
    assert m["camera"]["ate_rmse_mm"] == pytest.approx(0.0, abs=1e-6)
    assert m["hand"]["mpjpe_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["hand"]["root_err_mm_before"] == pytest.approx(30.0)
    assert m["timing"]["ingest_s"] > 0


def test_score_sees_a_known_translation_error(tiny, tmp_path):
    seq, obj, cams, joints = tiny
    run = tmp_path / "run"
    shifted = obj.copy()
    shifted[1:, :3, 3] += [0.01, 0.0, 0.0]  # 10 mm off after the first (aligning) frame
    _write_outputs(run, shifted, cams, joints, joints + [0.0, 0.004, 0.0])
    m = score(seq, run, compose())
    assert m["object"]["trans_err_mm_mean"] == pytest.approx(10.0 * 5 / 6)
    assert m["object"]["add_mean_mm"] == pytest.approx(10.0 * 5 / 6)
    assert m["hand"]["mpjpe_mm"] == pytest.approx(4.0)
    assert "mesh" not in m and "quality" not in m


def test_score_without_gt_reports_timing_only(tiny, tmp_path):
    import shutil

    seq, *_ = tiny
    shutil.rmtree(seq / "gt")
    run = tmp_path / "run"
    run_sequence(seq, run, compose(), until="ingest", log=lambda s: None)
    assert set(score(seq, run, compose())) == {"timing"}


def test_track_object_without_masks_fails_naming_the_folder_and_keeps_old_outputs(tiny, tmp_path):
    from egoaero.io import SequenceError
    from egoaero.pipeline import run_stage

    seq, *_ = tiny
    run = tmp_path / "run"
    old = run / "track_object" / "object_poses.npy"
    old.parent.mkdir(parents=True)
    np.save(old, np.eye(4)[None])
    with pytest.raises(SequenceError, match=r"masks/object.*needs object masks"):
        run_stage("track_object", seq, run, compose())
    assert np.array_equal(np.load(old), np.eye(4)[None])  # a failed stage leaves the previous outputs in place
    assert [p.name for p in run.iterdir()] == ["track_object"]  # and no temp folder behind


def test_track_object_needs_the_camera_poses_of_ego_motion_unless_told_not_to(tiny, tmp_path):
    from egoaero.io import SequenceError
    from egoaero.pipeline import run_stage

    import cv2

    seq, *_ = tiny
    (seq / "masks" / "object").mkdir(parents=True)
    for t in range(6):  # empty object masks: the object is never seen
        cv2.imwrite(str(seq / "masks" / "object" / f"{t:06d}.png"), np.zeros((48, 64), np.uint8))
    run = tmp_path / "run"
    with pytest.raises(SequenceError, match=r"ego_motion/camera_poses.npy: missing: track_object needs the ego_motion "
                                            r"stage's output \(run it first, or set tracker.ego_motion=false\)"):
        run_stage("track_object", seq, run, compose())
    (run / outputs.CAMERA_POSES).parent.mkdir(parents=True)
    np.save(run / outputs.CAMERA_POSES, np.tile(np.eye(4), (5, 1, 1)))
    with pytest.raises(SequenceError, match=r"expected \(6, 4, 4\) camera-to-world poses, got \(5, 4, 4\)"):
        run_stage("track_object", seq, run, compose())
    with pytest.raises(SequenceError, match=r"hand/joints.npy: missing: track_object needs the hand stage's output"):
        run_stage("track_object", seq, run, compose(["tracker.ego_motion=false"]))
    with pytest.raises(SequenceError, match=r"hand/joints.npy: missing: .*hand_surface_mm=0"):
        run_stage("track_object", seq, run, compose(["tracker.ego_motion=false", "tracker.hand_prior.enabled=false"]))
    record = run_stage("track_object", seq, run, compose(["tracker.ego_motion=false", "tracker.hand_prior.enabled=false",
                                                          "tracker.observation.hand_surface_mm=0"]))
    assert record["status"]["lost"] == 6  # empty masks: every frame reported lost, none guessed


def test_the_with_cad_oracle_takes_gt_poses_and_mesh_and_refuses_a_tracker_frame(tiny, tmp_path):
    from egoaero.pipeline import run_stage

    seq, obj, _, _ = tiny
    run = tmp_path / "run"
    oracle = compose(["tracker.method=gt", "recon.method=cad"])
    record = run_stage("track_object", seq, run, oracle)
    np.testing.assert_allclose(np.load(run / outputs.OBJECT_POSES), obj)
    assert np.load(run / outputs.OBJECT_VALID).all() and record["keyframes"] > 0
    stats = run_stage("reconstruct_object", seq, run, oracle)
    mesh = trimesh.load(run / outputs.OBJECT_MESH, force="mesh")
    np.testing.assert_allclose(mesh.extents, [0.06, 0.04, 0.1], atol=1e-6)
    assert stats["method"] == "cad" and stats["convex_parts"] >= 1
    with pytest.raises(ConfigError, match="tracker.method=gt"):
        run_stage("reconstruct_object", seq, run, compose(["recon.method=cad"]))


@pytest.mark.parametrize("stage, needed", [("assemble", outputs.HAND_VERTICES), ("retarget", outputs.CONTACT_DEMO),
                                           ("build_task", outputs.CONTACT_DEMO), ("evaluate", outputs.TASK_HEADER),
                                           ("reconstruct_object", outputs.OBJECT_KEYFRAMES)])
def test_a_stage_without_its_input_names_the_file_and_the_stage_to_run(tiny, tmp_path, stage, needed):
    from egoaero.io import SequenceError
    from egoaero.pipeline import run_stage

    seq, *_ = tiny
    producer = needed.split("/")[0]
    with pytest.raises(SequenceError) as err:
        run_stage(stage, seq, tmp_path / "run", compose())
    assert str(err.value) == (f"{tmp_path / 'run' / needed}: missing: {stage} needs the {producer} stage's output "
                              "(run it first)")
    assert not (tmp_path / "run" / stage).exists()  # nothing partial written
