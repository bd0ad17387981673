"""End-to-end smoke: synth -> validate -> run -> eval through the installed `egoaero` command."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.e2e
EGOAERO = [sys.executable, "-m", "egoaero.cli"]
SMALL = ["-o", "synth.width=320", "-o", "synth.height=240", "-o", "synth.focal=300"]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*EGOAERO, *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def sequence(tmp_path_factory) -> Path:
    seq = tmp_path_factory.mktemp("e2e") / "seq"
    res = _run("synth", str(seq), "--seed", "11", "--frames", "30", "--object", "can", "--motion", "pick_place")
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["frames"] == 30 and report["max_hand_occlusion"] > 0.0
    return seq


def test_validate_accepts_the_synthetic_sequence(sequence):
    res = _run("validate", str(sequence))
    assert res.returncode == 0, res.stderr
    assert "30 frames, 640x480" in res.stdout


def test_truncated_depth_fails_naming_the_file(sequence, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(sequence, bad)
    victim = bad / "depth" / "000017.png"
    victim.write_bytes(victim.read_bytes()[:300])
    res = _run("validate", str(bad))
    assert res.returncode == 2
    assert "000017.png" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_run_and_eval_write_the_metrics_json(sequence, tmp_path):
    run = tmp_path / "run"
    res = _run("run", str(sequence), "--out", str(run))
    assert res.returncode == 0, res.stderr
    manifest = json.loads((run / "ingest" / "sequence.json").read_text())
    assert manifest["frames"] == 30 and manifest["masks"] == {"object": True, "hand": True}
    out = tmp_path / "m.json"
    res = _run("eval", str(sequence), str(run), "--json", str(out))
    assert res.returncode == 0, res.stderr
    metrics = json.loads(out.read_text())
    assert metrics["timing"]["ingest_s"] > 0 and metrics["timing"]["ingest_fps"] > 0
    # track_object ran on the given masks and follows the can (clean sequence, 30 frames)
    status = np.load(run / "track_object" / "status.npy")
    assert status.shape == (30,) and (status == 0).sum() == 1
    assert metrics["object"]["adds_auc"] > 90 and metrics["object"]["rot_err_deg_mean"] < 5
    assert metrics["timing"]["track_object_fps"] > 0
    # hand: the depth correction removes most of the estimator's 2-5 cm depth bias; the camera is followed
    assert metrics["hand"]["root_err_mm_after"] < 0.4 * metrics["hand"]["root_err_mm_before"]
    assert metrics["camera"]["ate_rmse_mm"] < 10
    # assemble: one demo in the table frame, the object resting on the table at its first frame
    from egoaero.io.demo import read_demo

    demo = read_demo(run / "assemble" / "demo.npz")
    assert demo.header["frames"] == 30 and demo.header["table_plane"] == "fitted"
    first = int(np.flatnonzero(demo.object_valid)[0])
    np.testing.assert_allclose(demo.object_poses[first, :2, 3], 0.0, atol=5e-3)  # up to the light smoothing
    assert 0.0 < demo.object_poses[first, 2, 3] < 0.12  # the can's frame origin is above the table, near it
    # retarget: an Inspire-hand reference for every frame, scored by the retarget block
    ref = np.load(run / "retarget" / "reference.npz")
    assert ref["qpos"].shape == (30, 14) and np.isfinite(ref["qpos"]).all() and ref["root_qpos"].shape == (30, 6)
    assert 0 < metrics["retarget"]["tip_err_mm_median"] < 40
    # build_task: a self-contained task directory
    task = json.loads((run / "build_task" / "task.json").read_text())
    assert task["format"] == "egoaero-task/1" and task["object"]["mass_kg"] > 0 and task["object"]["collision"]
    assert all((run / "build_task" / p).is_file() for p in task["object"]["collision"] + [task["object"]["visual"]])
    assert np.load(run / "build_task" / "reference.npz")["robot_qpos"].shape == (30, 14)
    # evaluate: the replay baseline over the configured seeds, the policy block in the metrics
    rollouts = json.loads((run / "evaluate" / "rollouts.json").read_text())["rollouts"]
    assert len(rollouts) == 10 and all(r["steps"] == 29 and np.isfinite(r["E_ft"]) for r in rollouts)
    assert metrics["policy"]["kind"] == "replay" and 0.0 <= metrics["policy"]["SR"] <= 100.0
    assert metrics["policy"]["n_rollouts"] == 10


def test_a_depth_only_recording_runs_through_ego_motion(sequence, tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("rgb", "depth"):
        shutil.copytree(sequence / name, bare / name)
    for name in ("cam_K.txt", "meta.yaml"):
        shutil.copy(sequence / name, bare / name)
    (bare / "gt").mkdir()
    shutil.copy(sequence / "gt" / "camera_poses.npy", bare / "gt")
    run = tmp_path / "run"
    res = _run("run", str(bare), "--out", str(run), "--until", "ego_motion")
    assert res.returncode == 0, res.stderr
    assert not np.load(run / "hand" / "valid.npy").any()
    res = _run("eval", str(bare), str(run))
    assert res.returncode == 0, res.stderr
    metrics = json.loads(res.stdout)
    assert metrics["camera"]["ate_rmse_mm"] < 10 and metrics["timing"]["ego_motion_fps"] > 0


def test_user_mesh_and_hard_mode(tmp_path):
    import trimesh

    mesh = trimesh.creation.cylinder(radius=0.03, height=0.11, sections=32)
    mesh.apply_translation([0.2, -0.1, 0.4])  # synth re-bases it onto the table
    path = tmp_path / "thing.obj"
    mesh.export(path)
    seq = tmp_path / "user"
    res = _run("synth", str(seq), "--seed", "5", "--frames", "40", "--mesh", str(path), "--motion", "pour", "--hard",
               *SMALL)
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["object"] == "thing" and report["hidden_frames"] >= 5 and report["object_rotation_deg"] > 120
    assert _run("validate", str(seq)).returncode == 0
    missing = _run("synth", str(tmp_path / "x"), "--mesh", str(tmp_path / "nope.obj"))
    assert missing.returncode == 2 and "nope.obj" in missing.stderr


def test_a_hydra_multirun_sweeps_table1_rows_and_table1_collects_them(sequence, tmp_path):
    """scripts/multirun.py -m: one job per row, each running the sequences into its own output directory;
    scripts/table1.py --multirun reads the sweep back by experiment_name."""
    root = Path(__file__).resolve().parents[2]
    sweep = tmp_path / "sweep"
    res = subprocess.run([sys.executable, str(root / "scripts" / "multirun.py"), "-m",
                          "+experiment=retarget_only,full", "+until=ingest", "~sequences", f"+sequences={{s: {{path: {sequence}}}}}",
                          f"hydra.sweep.dir={sweep}"], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    jobs = sorted(p.parent.parent for p in sweep.glob("*/.hydra/config.yaml"))
    assert len(jobs) == 2
    names = []
    for job in jobs:
        metrics = json.loads((job / "runs" / "s" / "metrics.json").read_text())
        assert metrics["timing"]["ingest_s"] > 0 and not (job / "runs" / "s" / "hand").exists()
        names.append(yaml.safe_load((job / ".hydra" / "config.yaml").read_text())["experiment_name"])
        # the policy block evaluate would have written (the sweep stopped at ingest): what table1 collects
        metrics["policy"] = {"SR": 50.0 if names[-1] == "full" else 0.0, "n_rollouts": 2,
                             **dict.fromkeys(("E_r", "E_t", "E_j", "E_ft"), 1.0 if names[-1] == "full" else None)}
        (job / "runs" / "s" / "metrics.json").write_text(json.dumps(metrics))
    assert sorted(names) == ["full", "retarget_only"]
    out = tmp_path / "t1"
    res = subprocess.run([sys.executable, str(root / "scripts" / "table1.py"), "--multirun", str(sweep), "--out",
                          str(out)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    rows = {r["experiment"]: r for r in json.loads(out.with_suffix(".json").read_text())["rows"]}
    assert rows["full"]["SR"] == 50.0 and rows["retarget_only"]["SR"] == 0.0
