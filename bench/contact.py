"""Benchmark adaptive contact optimization on synthetic demos with injected hand errors; prints JSON.

Demos are built from each synthetic sequence's ground truth (gt object mesh and poses, hand mapped to the world
frame: any rigid frame serves as the table frame here), which keeps the benchmark at seconds rather than a full
pipeline run per sequence. Cases:
  gt            the ground-truth hand (what the optimization should leave nearly alone)
  estimator     the synthetic hand estimator's raw output (hand/estimates.npz: 2-5 cm depth bias, articulation noise)
  corrected     that output after the hand stage's depth correction (what the pipeline gives contact_opt)
  floating      the gt hand moved 5-20 mm away from the object (one offset per sequence)
  penetration   the gt hand moved 3-10 mm into the object
  wrong_finger  the gt hand floating 5-10 mm with the index finger lifted a further 15 mm (chain-weighted): a
                fixed index opposing finger would be wrong, the dynamic selection must pick another
The stage prior is the scripted phases grasp | manipulate | release (the paper's grasp/move/place), padded as
configured; --no-prior runs on the hand-object distance alone. Per case: the metrics contract's contact block
(mean ratios, max penetration and wrist shift over the set), the penetration beyond the light-contact allowance
(over every frame, and over the active window alone: frames outside it are returned unchanged by design),
the largest local finger displacement, the palm's deviation from a rigid translation, the object-pose change and
the optimization time per active frame.

    .venv/bin/python bench/contact.py [--data /tmp/bench_track] [--cases ...] [--no-prior] [-o contact.key=value]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import add_set_arguments, sequence, to_world  # noqa: E402

from egoaero.config import build_section, compose  # noqa: E402
from egoaero.contact.config import ContactConfig  # noqa: E402
from egoaero.contact.optimize import optimize_contacts  # noqa: E402
from egoaero.contact.regions import ContactRegions, joint_chain_weights, joint_fingers  # noqa: E402
from egoaero.geometry.surface import SurfaceSamples  # noqa: E402
from egoaero.hand.model import OpenHand  # noqa: E402
from egoaero.metrics import contact_metrics  # noqa: E402
from egoaero.pipeline.outputs import CONTACT_REPORT_KEYS  # noqa: E402

CASES = ("gt", "estimator", "corrected", "floating", "penetration", "wrong_finger")
PRIOR_PHASES = (1, 2, 3)  # egoaero.synth.motions.PHASE_NAMES: grasp, manipulate, release
INDEX = 1


def _away(verts: np.ndarray, object_poses: np.ndarray, centroid: np.ndarray) -> np.ndarray:
    """(T,3) unit direction from the object's centre to the palm's centre per frame (world)."""
    centre = np.einsum("tij,j->ti", object_poses[:, :3, :3], centroid) + object_poses[:, :3, 3]
    d = np.mean(verts, axis=1) - centre  # NaN rows (no hand) stay NaN
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)


def _corrected_hand(seq: Path) -> Path:
    """The hand stage's output for the sequence (run once, cached beside the sequence's bench runs)."""
    from egoaero.io import RunLayout
    from egoaero.pipeline.hand import HAND
    from egoaero.pipeline.stage import StageContext

    run = seq.parent / "runs" / "contact_hand" / seq.name
    if not (run / "hand" / "stage.json").is_file():
        HAND(StageContext(sequence=seq, run=RunLayout(run), params=compose([])))
    return run / "hand"


def build_case(seq: Path, case: str, regions: ContactRegions, rng: np.random.Generator, centroid: np.ndarray
               ) -> dict:
    gt = seq / "gt"
    cam = np.load(gt / "camera_poses.npy")
    obj = cam @ np.load(gt / "object_poses.npy")
    T = len(cam)
    if case == "estimator":
        est = np.load(seq / "hand" / "estimates.npz")
        valid = est["valid"].astype(bool)
        verts, joints = to_world(cam, est["vertices"]), to_world(cam, est["joints"])
        verts[~valid], joints[~valid] = np.nan, np.nan
    elif case == "corrected":
        hand = _corrected_hand(seq)
        valid = np.load(hand / "valid.npy")
        verts = to_world(cam, np.load(hand / "vertices.npy").astype(float))
        joints = to_world(cam, np.load(hand / "joints.npy"))
    else:
        valid = np.ones(T, bool)
        verts = to_world(cam, np.load(gt / "hand_vertices.npy").astype(float))
        joints = to_world(cam, np.load(gt / "hand_joints.npy"))
    away = _away(verts, obj, centroid)
    shift = np.zeros((T, 3))
    if case == "floating":
        shift = away * rng.uniform(0.005, 0.020)
    elif case == "penetration":
        shift = -away * rng.uniform(0.003, 0.010)
    elif case == "wrong_finger":
        shift = away * rng.uniform(0.005, 0.010)
        lift = 0.015
        va = regions.chain_weight * (regions.finger == INDEX)
        verts = verts + va[None, :, None] * away[:, None] * lift
        ja = joint_chain_weights(joints) * (joint_fingers() == INDEX)
        joints = joints + ja[..., None] * away[:, None] * lift
    verts = (verts + shift[:, None]).astype(np.float32)
    joints = joints + shift[:, None]
    return {"verts": verts, "joints": joints, "valid": valid, "obj": obj,
            "prior": np.isin(np.load(gt / "phase.npy"), PRIOR_PHASES)}


def run_case(demo: dict, regions: ContactRegions, surface: SurfaceSamples, cfg: ContactConfig, use_prior: bool,
             tolerance: float) -> dict:
    obj_before = demo["obj"].copy()
    res = optimize_contacts(demo["verts"], demo["joints"], demo["valid"], demo["obj"], np.ones(len(demo["obj"]), bool),
                            regions, surface, cfg, demo["prior"] if use_prior else None)
    r = res.report
    row = contact_metrics(*[r[k] for k in CONTACT_REPORT_KEYS], contact_tolerance=tolerance)
    # The same block on the pad medians (what quality assessment measures), for comparison.
    med = dict(r, gaps_before=r["pad_median_before"], gaps_after=r["pad_median_after"])
    medians = contact_metrics(*[med[k] for k in CONTACT_REPORT_KEYS], contact_tolerance=tolerance)
    row["pad_median_ratio_before"] = medians["contact_ratio_before"]
    row["pad_median_ratio_after"] = medians["contact_ratio_after"]
    act = r["active"]
    whole = (r["translation"] + r["pushback"])[:, None]
    local = np.linalg.norm(res.hand_vertices.astype(float) - demo["verts"].astype(float) - whole, axis=-1)
    palm = regions.finger < 0
    pen = r["penetration_after"]
    row.update({
        "active_frames": int(act.sum()),
        "penetration_mm_max_before": 1000 * float(np.nanmax(r["penetration_before"])),
        "penetration_mm_beyond_allowance_max_after": 1000 * max(
            0.0, float(np.nanmax(pen)) - cfg.penetration_epsilon) if np.isfinite(pen).any() else 0.0,
        # The window is what the optimization answers for; frames outside it are returned unchanged by design.
        "penetration_mm_beyond_allowance_max_after_window": 1000 * max(
            0.0, float(np.nanmax(pen[act])) - cfg.penetration_epsilon) if np.isfinite(pen[act]).any() else 0.0,
        "finger_offset_mm_max": 1000 * float(np.nanmax(local[act])) if act.any() else 0.0,
        "palm_nonrigid_mm_max": 1000 * float(np.nanmax(local[act][:, palm])) if act.any() else 0.0,
        "object_pose_change_max": float(np.nanmax(np.abs(demo["obj"] - obj_before))),
        "ms_per_active_frame": 1000 * res.optimize_seconds / max(int(act.sum()), 1),
    })
    return row


def summarise(rows: list[dict]) -> dict:
    def values(key):
        return [r[key] for r in rows if r.get(key) is not None]

    out = {"sequences": len(rows), "grasp_frames": int(sum(values("grasp_frames")))}
    for key in ("contact_ratio_before", "contact_ratio_after", "pad_median_ratio_before",
                "pad_median_ratio_after"):
        v = values(key)
        out[key] = round(float(np.mean(v)), 4) if v else None
        out[key.replace("ratio", "ratio_min")] = round(float(np.min(v)), 4) if v else None
    for key in ("penetration_mm_max_before", "penetration_mm_max_after", "penetration_mm_beyond_allowance_max_after",
                "penetration_mm_beyond_allowance_max_after_window",
                "wrist_shift_mm_max", "finger_offset_mm_max", "palm_nonrigid_mm_max", "object_pose_change_max"):
        out[key] = round(float(np.max(values(key))), 4)
    out["ms_per_active_frame"] = round(float(np.mean(values("ms_per_active_frame"))), 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_set_arguments(ap, "contact")
    ap.set_defaults(data=Path("/tmp/bench_track"))
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    ap.add_argument("--no-prior", action="store_true", help="no stage prior: the window from hand-object distance")
    ap.add_argument("--per-sequence", action="store_true", help="also print each sequence's row")
    args = ap.parse_args()
    params = compose(args.override)
    cfg = build_section(ContactConfig, params, "contact")
    tolerance = float(params["score"]["contact_tolerance"])
    hand = OpenHand()
    regions = ContactRegions.from_labels(hand.regions.label, hand.regions.finger, hand.regions.chain_weight)
    rows: dict[str, list[dict]] = {c: [] for c in args.cases}
    t0 = time.perf_counter()
    for i, spec in enumerate(args.sequences):
        name, motion = spec.split(":")
        seq = sequence(args.data, name, motion, False, args.seed + i, args.frames)
        mesh = trimesh.load(seq / "gt" / "object_mesh.obj", force="mesh")
        surface = SurfaceSamples.from_mesh(mesh, cfg.surface_samples, np.random.default_rng(cfg.seed))
        centroid = np.asarray(mesh.vertices).mean(axis=0)
        for c, case in enumerate(args.cases):
            rng = np.random.default_rng(1000 * (args.seed + i) + c)
            demo = build_case(seq, case, regions, rng, centroid)
            row = run_case(demo, regions, surface, cfg, not args.no_prior, tolerance)
            row["sequence"] = seq.name
            rows[case].append(row)
    out = {"bench": "contact", "prior": not args.no_prior, "contact_tolerance_mm": 1000 * tolerance,
           "penetration_allowance_mm": 1000 * cfg.penetration_epsilon, "seconds": round(time.perf_counter() - t0, 2),
           "cases": {case: summarise(r) for case, r in rows.items()}}
    if args.per_sequence:
        out["rows"] = {case: [{k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()} for row in r]
                       for case, r in rows.items()}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
