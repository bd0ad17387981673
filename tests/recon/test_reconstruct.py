"""recon config, refine-and-align through a mesh file, the TSDF baseline's mesh, cleaning, stats, coacd parts."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from egoaero.config import ConfigError, compose
from egoaero.geometry import so3
from egoaero.pipeline.reconstruct_object import recon_config
from egoaero.recon.reconstruct import DecompositionConfig, ReconConfig, clean, decompose, mesh_stats, refine


def _mug_like() -> trimesh.Trimesh:
    body = trimesh.creation.cylinder(radius=0.04, height=0.1)
    handle = trimesh.creation.box((0.03, 0.012, 0.05))
    handle.apply_translation((0.05, 0.0, 0.0))
    knob = trimesh.creation.icosphere(subdivisions=2, radius=0.012)
    knob.apply_translation((0.0, 0.03, 0.05))
    return trimesh.util.concatenate([body, handle, knob])


def test_conf_composes_and_bad_values_name_the_key():
    cfg = recon_config(compose())
    assert cfg.method == "neural" and cfg.refine == "none" and cfg.neural.iterations > 0
    assert recon_config(compose(["recon.method=tsdf"])).method == "tsdf"
    with pytest.raises(ConfigError, match="recon.method must be one of neural, tsdf"):
        recon_config(compose(["recon.method=poisson"]))
    with pytest.raises(ConfigError, match="recon.refine=mesh_file needs recon.refine_mesh"):
        recon_config(compose(["recon.refine=mesh_file"]))


def test_refine_aligns_a_mesh_file_onto_the_coarse_mesh(tmp_path):
    truth = _mug_like()
    rng = np.random.default_rng(4)
    R, s = so3.random_rotation(rng), 2.5
    external = truth.copy()
    external.vertices = s * truth.vertices @ R.T + [0.3, -0.1, 0.2]
    path = tmp_path / "sam3d.obj"
    external.export(path)
    final, result = refine(truth, ReconConfig(refine="mesh_file", refine_mesh=str(path)))
    assert result is not None and abs(result.transform.scale * s - 1.0) < 0.01
    d = np.abs(trimesh.proximity.signed_distance(truth, final.sample(500, seed=0)))
    assert np.percentile(d, 95) < 0.002
    with pytest.raises(FileNotFoundError, match="missing.obj: recon.refine_mesh names no file"):
        refine(truth, ReconConfig(refine="mesh_file", refine_mesh=str(tmp_path / "missing.obj")))
    assert refine(truth, ReconConfig())[0] is truth  # refine=none: M_O = M_coarse


def test_clean_keeps_the_largest_part_and_stats_describe_it():
    big = trimesh.creation.box((0.1, 0.1, 0.1))
    crumb = trimesh.creation.icosphere(radius=0.005)
    crumb.apply_translation((0.3, 0, 0))
    mesh = clean(trimesh.util.concatenate([big, crumb]))
    stats = mesh_stats(mesh)
    assert stats["watertight"] and abs(stats["volume_m3"] - 1e-3) < 1e-9
    np.testing.assert_allclose(stats["extents_m"], [0.1, 0.1, 0.1])


def test_decompose_gives_convex_parts_of_the_mesh():
    box = trimesh.creation.box((0.1, 0.05, 0.02))
    parts = decompose(box, DecompositionConfig())
    assert parts and all(p.is_convex for p in parts)
    assert abs(sum(p.volume for p in parts) - box.volume) < 0.1 * box.volume


def test_a_run_without_keyframes_writes_stats_and_no_mesh(tmp_path):
    from egoaero.pipeline import outputs, run_stage

    seq = tmp_path / "seq"
    run = tmp_path / "run"
    (run / "track_object").mkdir(parents=True)
    np.savez(run / outputs.OBJECT_KEYFRAMES, frames=np.zeros(0, np.int64), poses=np.zeros((0, 4, 4)),
             quality=np.zeros(0))
    seq.mkdir()
    record = run_stage("reconstruct_object", seq, run, compose())
    assert record["keyframes"] == 0 and record["mesh"] is None
    assert (run / outputs.OBJECT_MESH_STATS).is_file() and not (run / outputs.OBJECT_MESH).exists()
