"""Benchmark of the `quality` stage's collection decision on a labelled set of synthetic demos.

Demos are built directly in the table frame (no rendering): a built-in object, a synthesized grasp and a scripted
motion (egoaero.synth), the hand as a hand estimator gives it after depth correction (articulation and root
orientation noise, a few mm of translation error), object poses with tracker-like noise and a clean tracker report.
Labels and what makes them:
    good       -> accept:      the estimator's errors only
    repairable -> repairable:  the hand floating 5-20 mm off the object, or 3-8 mm into it (within delta_max)
    broken     -> recapture:   object track failure (lost frames; jumping poses with high residuals; a drifting
                               pose with rising residuals), wrong articulation (hyperextended or sideways-bent
                               fingers), or the hand 5-12 cm from the object while the object moves
Objects, motions, seeds and failure sizes vary per demo. Thresholds were tuned on `--split tune` (seeds 1000+);
report `--split heldout` (seeds 5000+), never tuned on.

    .venv/bin/python bench/quality.py --split heldout --count 48
prints JSON: accuracy, the confusion matrix (rows: true label, columns: decision), per-kind accuracy, failure
attribution accuracy for the broken demos.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from egoaero.config import build  # noqa: E402
from egoaero.demo.assemble import FORMAT, Demo  # noqa: E402
from egoaero.geometry import so3  # noqa: E402
from egoaero.geometry.surface import SurfaceSamples  # noqa: E402
from egoaero.hand.model import HandShape, OpenHand  # noqa: E402
from egoaero.hand.skeleton import FINGER_BONES  # noqa: E402
from egoaero.object.result import TrackStatus  # noqa: E402
from egoaero.quality.config import QualityConfig  # noqa: E402
from egoaero.quality.score import assess  # noqa: E402
from egoaero.quality.tracking import TrackEvidence  # noqa: E402
from egoaero.synth.generate import SynthConfig, SynthPipeline  # noqa: E402
from egoaero.synth.grasp import synthesize_grasp  # noqa: E402
from egoaero.synth.motions import MOTIONS, plan_motion  # noqa: E402
from egoaero.synth.objects import OBJECT_NAMES, make_object  # noqa: E402

LABEL = {"good": "accept", "repairable": "repairable", "broken": "recapture"}
KINDS = ("good", "repairable:float", "repairable:penetrate", "broken:track_lost", "broken:track_jump",
         "broken:track_drift", "broken:articulation", "broken:hand_far")
EXPECTED_ATTRIBUTION = {"track_lost": "object_tracking", "track_jump": "object_tracking",
                        "track_drift": "object_tracking", "articulation": "hand_articulation",
                        "hand_far": "object_motion_without_contact"}
SPLIT_SEED = {"tune": 1000, "heldout": 5000}


def _smooth_noise(rng: np.random.Generator, T: int, sigma: float, window: int = 5) -> np.ndarray:
    x = rng.normal(0, sigma, (T, 3))
    k = np.ones(window) / window
    return np.stack([np.convolve(x[:, i], k, mode="same") for i in range(3)], axis=1)


def make_demo(seed: int, kind: str, frames: int) -> tuple[Demo, SurfaceSamples, np.ndarray, TrackEvidence, dict]:
    """One labelled demo: (demo, object surface, mesh centroid, tracker evidence, info)."""
    rng = np.random.default_rng(seed)
    name = OBJECT_NAMES[int(rng.integers(len(OBJECT_NAMES)))]
    motion = MOTIONS[int(rng.integers(len(MOTIONS)))]
    synth_cfg = SynthConfig.from_mapping({**yaml.safe_load((ROOT / "conf/synth/default.yaml").read_text()),
                                          "frames": frames})
    obj = make_object(name, rng)
    hand = OpenHand(HandShape(scale=float(rng.uniform(0.92, 1.06))))
    surface = SurfaceSamples.from_mesh(obj.mesh, 20000, rng)
    grasp = synthesize_grasp(hand, obj.grasp, surface, rng, synth_cfg.contact_gap, synth_cfg.palm_clearance)
    pipe = SynthPipeline(synth_cfg, seed, motion, False, object_name=name)
    obj0, travel = pipe._initial_pose_and_travel(obj, rng)
    plan = plan_motion(motion, frames, obj0, grasp, travel, rng, False)
    T = frames
    # The hand as the estimator gives it after depth correction and the assemble stage's smoothing.
    rotvecs = plan.hand_rotvecs + rng.normal(0, np.deg2rad(4.0), plan.hand_rotvecs.shape)
    hand_poses = plan.hand_poses.copy()
    hand_poses[:, :3, :3] = hand_poses[:, :3, :3] @ so3.exp(rng.normal(0, np.deg2rad(1.5), (T, 3)))
    shift = rng.normal(0, 0.0015, 3)[None] + _smooth_noise(rng, T, 0.002)
    info = {"seed": seed, "object": name, "motion": motion, "kind": kind}
    grasped = np.flatnonzero(plan.grasped)
    centroid = np.asarray(obj.mesh.centroid, float)
    # away from the object: the back of the hand (the hand frame's +z; the palm faces -z)
    away = plan.hand_poses[grasped, :3, 2].mean(axis=0)
    away /= np.linalg.norm(away)
    sub = kind.split(":")[1] if ":" in kind else ""
    if sub == "float":
        d = float(rng.uniform(0.005, 0.020))
        shift += away * d
        info["offset_mm"] = round(d * 1000, 1)
    elif sub == "penetrate":
        d = float(rng.uniform(0.003, 0.008))
        shift -= away * d
        info["offset_mm"] = round(-d * 1000, 1)
    elif sub == "hand_far":
        direction = so3.exp(rng.normal(0, 0.6, 3)) @ away
        d = float(rng.uniform(0.05, 0.12))
        shift += direction * d
        info["offset_mm"] = round(d * 1000, 1)
    elif sub == "articulation":
        n = len(grasped)
        length = int(n * rng.uniform(0.4, 1.0))
        start = int(grasped[0] + rng.integers(0, n - length + 1))
        frames_bad = slice(start, start + length)
        fingers = rng.choice(["index", "middle", "ring", "little"], size=int(rng.integers(2, 5)), replace=False)
        mode = str(rng.choice(["hyperextend", "sideways"]))
        for f in fingers:
            bone = FINGER_BONES[f][int(rng.integers(1, 3))]  # PIP or DIP
            angle = np.deg2rad(rng.uniform(50, 80))
            axis = 1 if mode == "hyperextend" else 2
            rotvecs[frames_bad, bone, :] = 0.0
            rotvecs[frames_bad, bone, axis] = -angle if mode == "hyperextend" else angle
        info.update(mode=mode, fingers=list(map(str, fingers)), frames_bad=length)
    hand_poses[:, :3, 3] += shift
    state = hand.forward(hand_poses, rotvecs)
    verts, joints = state.vertices.astype(np.float32), state.joints
    hand_valid = np.ones(T, bool)
    missing = rng.choice(T, size=int(0.03 * T), replace=False)
    hand_valid[missing] = False
    verts[~hand_valid] = np.nan
    joints[~hand_valid] = np.nan
    # Object: tracker-like noise, smoothed a little; a clean tracker report.
    obj_poses = plan.object_poses.copy()
    obj_poses[:, :3, 3] += _smooth_noise(rng, T, 0.0008, 3)
    obj_poses[:, :3, :3] = obj_poses[:, :3, :3] @ so3.exp(rng.normal(0, np.deg2rad(0.3), (T, 3)))
    obj_valid = np.ones(T, bool)
    status = np.full(T, int(TrackStatus.TRACKED), np.int8)
    status[0] = int(TrackStatus.INITIALIZED)
    residual = rng.uniform(0.7, 1.6, T)
    inliers = rng.uniform(0.8, 0.97, T)
    if sub.startswith("track_"):
        n = len(grasped)
        length = int(n * rng.uniform(0.3, 0.7))
        start = int(grasped[0] + rng.integers(0, n - length + 1))
        bad = np.arange(start, start + length)
        if sub == "track_lost":
            status[bad] = rng.choice([int(TrackStatus.LOST), int(TrackStatus.REJECTED)], size=len(bad))
            obj_valid[bad] = False
            obj_poses[bad] = np.nan
            residual[bad] = np.nan
            inliers[bad] = 0.0
        elif sub == "track_jump":
            for t in bad:
                obj_poses[t, :3, 3] += rng.normal(0, 0.04, 3)
                obj_poses[t, :3, :3] = obj_poses[t, :3, :3] @ so3.exp(rng.normal(0, np.deg2rad(30), 3))
            residual[bad] = rng.uniform(6, 20, len(bad))
            inliers[bad] = rng.uniform(0.1, 0.5, len(bad))
        else:  # drift: the pose slides away smoothly, the residual grows with it
            s = np.linspace(0, 1, len(bad))
            direction = rng.normal(0, 1, 3)
            direction /= np.linalg.norm(direction)
            size = rng.uniform(0.04, 0.10)
            obj_poses[bad, :3, 3] += (s * size)[:, None] * direction
            obj_poses[start + length:, :3, 3] += size * direction
            residual[start:] = 1.0 + 60.0 * np.concatenate([s * size, np.full(T - start - length, size)])
        info["track_frames_bad"] = length
    label = np.asarray(hand.regions.label)
    header = {"format": FORMAT, "frames": T, "fps": synth_cfg.fps, "units": "metres", "hand": "right",
              "hand_model": "open_hand", "object_mesh": None}
    demo = Demo(hand_vertices=verts, hand_joints=joints, hand_valid=hand_valid,
                hand_interpolated=np.zeros(T, bool), hand_faces=hand.faces, hand_label=label,
                hand_finger=np.asarray(hand.regions.finger), hand_chain_weight=np.asarray(hand.regions.chain_weight),
                object_poses=obj_poses, object_valid=obj_valid, camera_poses=np.tile(np.eye(4), (T, 1, 1)),
                table_from_world=np.eye(4), header=header)
    # the assessment uses its own samples of the (here: true) mesh, as the stage does of the reconstruction
    est_surface = SurfaceSamples.from_mesh(obj.mesh, 20000, np.random.default_rng(0))
    return demo, est_surface, centroid, TrackEvidence(status, residual, inliers), info


def _apply(mapping: dict, overrides: list[str]) -> dict:
    for item in overrides:
        key, value = item.split("=", 1)
        parts = key.split(".")
        if parts[0] == "quality":
            parts = parts[1:]
        node = mapping
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = yaml.safe_load(value)
    return mapping


def run_one(args: tuple[int, str, int, dict]) -> dict:
    seed, kind, frames, cfg_map = args
    cfg = build(QualityConfig, cfg_map, "quality")
    demo, surface, centroid, evidence, info = make_demo(seed, kind, frames)
    a = assess(demo, surface, centroid, evidence, cfg)
    truth = LABEL[kind.split(":")[0]]
    row = {**info, "label": truth, "decision": a.decision, "score": round(a.score, 4),
           "terms": {k: round(v, 4) for k, v in a.terms.items()}, "attribution": a.attribution}
    sub = kind.split(":")[1] if ":" in kind else ""
    if sub in EXPECTED_ATTRIBUTION:
        row["attribution_ok"] = bool(a.attribution) and a.attribution[0] == EXPECTED_ATTRIBUTION[sub]
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", choices=tuple(SPLIT_SEED), default="heldout")
    ap.add_argument("--count", type=int, default=48, help="demos (cycling through the kinds)")
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rows", action="store_true", help="include every demo's row")
    ap.add_argument("-o", "--override", action="append", default=[], help="quality.key=value")
    args = ap.parse_args()
    cfg_map = _apply(yaml.safe_load((ROOT / "conf/quality/default.yaml").read_text()), args.override)
    build(QualityConfig, cfg_map, "quality")
    base = SPLIT_SEED[args.split]
    jobs = [(base + i, KINDS[i % len(KINDS)], args.frames, cfg_map) for i in range(args.count)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(run_one, jobs))
    labels = ("accept", "repairable", "recapture")
    confusion = {t: {p: 0 for p in labels} for t in labels}
    for r in rows:
        confusion[r["label"]][r["decision"]] += 1
    per_kind = {}
    for kind in KINDS:
        sel = [r for r in rows if r["kind"] == kind]
        if sel:
            per_kind[kind] = round(sum(r["decision"] == r["label"] for r in sel) / len(sel), 3)
    attributed = [r["attribution_ok"] for r in rows if "attribution_ok" in r]
    out = {
        "split": args.split, "seeds": [base, base + args.count - 1], "demos": len(rows), "frames": args.frames,
        "accuracy": round(sum(r["decision"] == r["label"] for r in rows) / max(len(rows), 1), 4),
        "confusion_matrix": {"rows_true_columns_decision": confusion},
        "per_kind_accuracy": per_kind,
        "broken_attribution_accuracy": round(sum(attributed) / len(attributed), 4) if attributed else None,
        "wrong": [{k: r[k] for k in ("seed", "kind", "object", "motion", "decision", "score", "terms")}
                  for r in rows if r["decision"] != r["label"]],
        "seconds": round(time.perf_counter() - t0, 1),
        "overrides": args.override,
    }
    if args.rows:
        out["rows"] = rows
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
