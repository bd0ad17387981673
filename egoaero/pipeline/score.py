"""Stage `score` / `egoaero eval`: compare whatever a run holds with the sequence's gt/ (metrics contract).

Each block is computed only when the run has that stage's output and the sequence has the matching ground
truth; a sequence without gt/ gets the timing block alone.

Model-free tracking defines its own canonical object frame (from the first reliable observation), so object
poses and meshes are compared after aligning that frame to the ground-truth object frame at the first frame the
tracker reports valid — the protocol of BundleTrack/BundleSDF evaluations, which are given the first pose.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import numpy as np
import trimesh

from egoaero.config import section
from egoaero.geometry import se3
from egoaero.io import RunLayout, Sequence
from egoaero.metrics import (camera_metrics, hand_metrics, mesh_metrics, object_metrics, quality_metrics)
from egoaero.pipeline import outputs

Block = Callable[[Path, Sequence, dict[str, Any]], dict[str, Any] | None]


def _canonical_to_object(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(4,4) transform taking canonical-frame coordinates to gt object-frame coordinates, from the first valid
    frame: gt^-1 pred."""
    first = int(np.flatnonzero(valid)[0])
    return se3.inverse(gt[first]) @ pred[first]


def _load_poses(run: Path) -> tuple[np.ndarray, np.ndarray] | None:
    path = run / outputs.OBJECT_POSES
    if not path.is_file():
        return None
    pred = np.load(path)
    valid_path = run / outputs.OBJECT_VALID
    valid = np.load(valid_path).astype(bool) if valid_path.is_file() else np.isfinite(pred).all(axis=(1, 2))
    return pred, valid


def object_block(run: Path, seq: Sequence, cfg: dict[str, Any]) -> dict[str, Any] | None:
    loaded = _load_poses(run)
    if loaded is None or seq.gt is None or seq.gt.object_poses is None or seq.gt.object_mesh is None:
        return None
    pred, valid = loaded
    gt = seq.gt.object_poses
    if not valid.any():
        aligned = pred
    else:
        aligned = pred @ se3.inverse(_canonical_to_object(pred, gt, valid))
    mesh = trimesh.load(str(seq.gt.object_mesh), force="mesh")
    points = mesh.sample(2000, seed=0) if hasattr(mesh, "sample") else mesh.vertices
    return object_metrics(aligned, gt, np.asarray(points), valid=valid, auc_max_distance=cfg["auc_max_distance"])


def mesh_block(run: Path, seq: Sequence, cfg: dict[str, Any]) -> dict[str, Any] | None:
    path = run / outputs.OBJECT_MESH
    if not path.is_file() or seq.gt is None or seq.gt.object_mesh is None:
        return None
    recon = trimesh.load(str(path), force="mesh")
    loaded = _load_poses(run)
    if loaded is not None and seq.gt.object_poses is not None and loaded[1].any():
        recon.apply_transform(_canonical_to_object(loaded[0], seq.gt.object_poses, loaded[1]))
    truth = trimesh.load(str(seq.gt.object_mesh), force="mesh")
    return mesh_metrics(recon, truth, n_samples=cfg["mesh_samples"], seed=cfg["mesh_seed"],
                        fscore_threshold=cfg["fscore_threshold"])


def hand_block(run: Path, seq: Sequence, cfg: dict[str, Any]) -> dict[str, Any] | None:
    after = run / outputs.HAND_JOINTS_AFTER
    if not after.is_file() or seq.gt is None or seq.gt.hand_joints is None:
        return None
    valid_path = run / outputs.HAND_VALID
    valid = np.load(valid_path).astype(bool) if valid_path.is_file() else None
    before = np.load(run / outputs.HAND_JOINTS_BEFORE)
    return hand_metrics(before, np.load(after), seq.gt.hand_joints, valid_before=valid, valid_after=valid)


def camera_block(run: Path, seq: Sequence, cfg: dict[str, Any]) -> dict[str, Any] | None:
    path = run / outputs.CAMERA_POSES
    if not path.is_file() or seq.gt is None or seq.gt.camera_poses is None:
        return None
    return camera_metrics(np.load(path), seq.gt.camera_poses)


def quality_block(run: Path, seq: Sequence, cfg: dict[str, Any]) -> dict[str, Any] | None:
    path = run / outputs.QUALITY_REPORT
    return quality_metrics(json.loads(path.read_text())) if path.is_file() else None


def policy_block(run: Path, seq: Sequence, cfg: dict[str, Any]) -> dict[str, Any] | None:
    path = run / outputs.POLICY_METRICS
    return json.loads(path.read_text()) if path.is_file() else None


BLOCKS: dict[str, Block] = {
    "object": object_block,
    "mesh": mesh_block,
    "hand": hand_block,
    "camera": camera_block,
    "quality": quality_block,
    "policy": policy_block,
}


def timing_block(run: Path) -> dict[str, float]:
    """<stage>_s and <stage>_fps from every stage record in the run."""
    layout = RunLayout(run)
    out: dict[str, float] = {}
    for name in layout.recorded_stages():
        record = json.loads(layout.stage_record_path(name).read_text())
        if "seconds" in record:
            out[f"{name}_s"] = record["seconds"]
        if "fps" in record:
            out[f"{name}_fps"] = record["fps"]
    return out


def score(sequence: Path, run: Path, params: dict[str, Any]) -> dict[str, Any]:
    """The metrics contract for a run of a sequence (keys present only for the stages that ran)."""
    cfg = section(params, "score", {"auc_max_distance": float, "mesh_samples": int, "mesh_seed": int,
                                     "fscore_threshold": float, "contact_tolerance": float, "policy": dict})
    seq = Sequence.open(sequence)
    metrics: dict[str, Any] = {}
    for name, block in BLOCKS.items():
        result = block(run, seq, cfg)
        if result is not None:
            metrics[name] = result
    metrics["timing"] = timing_block(run)
    return metrics
