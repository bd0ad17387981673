"""Stage `score` / `egoaero eval`: compare whatever a run holds with the sequence's gt/ (metrics contract).

Each block is computed only when the run has that stage's output and the sequence has the matching ground
truth; a sequence without gt/ gets the timing block alone. The contact, quality, retarget and policy blocks
measure a run against itself (before/after optimization, robot against human), so they need no gt/.

Model-free tracking defines its own canonical object frame (from the first reliable observation), so object
poses and meshes are compared after aligning that frame to the ground-truth object frame at the first frame the
tracker reports valid — the protocol of BundleTrack/BundleSDF evaluations, which are given the first pose.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
import trimesh

from egoaero.config import section
from egoaero.geometry import se3
from egoaero.io import RunLayout, Sequence
from egoaero.metrics import (camera_metrics, contact_metrics, hand_metrics, mesh_metrics, object_metrics,
                             quality_metrics, retarget_metrics)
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


def _load_report(path: Path, required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The arrays of a stage's npz report, with every required key present (ValueError naming the file if not)."""
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise ValueError(f"{path}: unreadable as .npz ({err})") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ValueError(f"{path}: not an .npz archive (a single .npy array)")
    try:
        with data:
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:  # truncated member, pickled object array
        raise ValueError(f"{path}: unreadable as .npz ({err})") from None
    missing = [key for key in required if key not in arrays]
    if missing:
        raise ValueError(f"{path}: missing array(s) {', '.join(missing)} (expected {', '.join(required)})")
    return arrays


def contact_block(run: Path, seq: Sequence, cfg: dict[str, Any]) -> dict[str, Any] | None:
    path = run / outputs.CONTACT_REPORT
    if not path.is_file():
        return None
    r = _load_report(path, outputs.CONTACT_REPORT_KEYS)
    try:
        return contact_metrics(r["gaps_before"], r["gaps_after"], r["grasp"].astype(bool),
                               r["opposing_finger"].astype(np.int64), r["penetration_after"], r["wrist_before"],
                               r["wrist_after"], contact_tolerance=cfg["contact_tolerance"])
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


def retarget_block(run: Path, seq: Sequence, cfg: dict[str, Any]) -> dict[str, Any] | None:
    path = run / outputs.RETARGET_REPORT
    if not path.is_file():
        return None
    r = _load_report(path, outputs.RETARGET_REPORT_KEYS)
    try:
        arrays = [np.asarray(r[key], dtype=float) for key in outputs.RETARGET_REPORT_KEYS]
        n = len(r["robot_tips"]) if r["robot_tips"].ndim else 0
        valid = r["valid"].astype(bool) if "valid" in r else np.ones(n, bool)
        if valid.shape != (n,):
            raise ValueError(f"valid must have shape ({n},), got {valid.shape}")
        # A frame with a missing (non-finite) position has no error to report; skip it rather than poison the median.
        for key, a in zip(outputs.RETARGET_REPORT_KEYS, arrays):
            if a.ndim != 3 or len(a) != n:
                raise ValueError(f"{key} must have shape ({n}, K, 3), got {a.shape}")
            valid = valid & np.isfinite(a.reshape(n, -1)).all(axis=1)
        return retarget_metrics(*arrays, valid=valid)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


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
    "contact": contact_block,
    "quality": quality_block,
    "retarget": retarget_block,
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
