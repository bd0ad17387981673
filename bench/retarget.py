"""Benchmark retargeting (stage retarget) on the synthetic set; prints JSON.

Per sequence, the human hand is mapped to the world frame (any rigid frame serves as the table frame here) and
retargeted to the Inspire hand; two hands per sequence:
  gt         the ground-truth hand (the synthetic grasps: power grasps whose thumb and hooked fingers the Inspire
             hand's 6 coupled joints often cannot reach)
  estimator  the synthetic hand estimator's raw output (articulation noise, depth bias), frames it misses invalid
plus `reachable`: robot-reachable hands (a smooth random trajectory of root poses and finger joints inside the
limits, the robot's own keypoints given as the human joints), which the solver must recover (up to the temporal
terms). Reported: the metrics contract's
retarget block over all valid frames (tip_err_mm_median, keypoint_err_mm_median), the fingertip median over the
fingers whose pose is within the robot's range (no joint held at a limit the human pose pushes past), per-finger
medians, the in-range share, solver frames/s and the process's peak RSS.

    .venv/bin/python bench/retarget.py [--data /tmp/bench_track] [--frames 120] [-o robot.retarget.key=value]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import add_set_arguments, sequence, to_world  # noqa: E402

from egoaero.config import build_section, compose  # noqa: E402
from egoaero.metrics import retarget_metrics  # noqa: E402
from egoaero.robot.config import RobotConfig  # noqa: E402
from egoaero.robot.hand import FINGERTIP_HUMAN, PALM_HUMAN, RobotHandSpec, robot_hand  # noqa: E402
from egoaero.robot.retarget import Retargeted, retarget  # noqa: E402


def reachable_hand(spec: RobotHandSpec, T: int, rng: np.random.Generator) -> np.ndarray:
    """(T,21,3) 'human' joints that are the robot's own keypoints along a smooth random reachable trajectory
    (root and finger joints interpolated between random keyframes 15 frames apart)."""
    tree = spec.tree
    names = tree.driven
    keys = np.arange(0, T + 15, 15)
    kq = np.zeros((len(keys), len(names)))
    root = [names.index(n) for n in spec.root_joints]
    kq[:, root[:3]] = rng.uniform(-0.3, 0.3, (len(keys), 3))
    # a human wrist turns well under 2 rad/s: keyframe orientations a random walk of +-0.5 rad per 0.5 s
    kq[:, root[3:]] = rng.uniform(-np.pi, np.pi, 3) + np.cumsum(rng.uniform(-0.5, 0.5, (len(keys), 3)), axis=0)
    fi = [names.index(n) for n in spec.finger_joints]
    kq[:, fi] = rng.uniform(tree.lower[fi], tree.upper[fi], (len(keys), len(fi)))
    q = np.stack([np.interp(np.arange(T), keys, kq[:, j]) for j in range(len(names))], axis=1)
    links = list(spec.palm_links) + list(spec.tip_links) + list(spec.keypoint_links)
    p = tree.forward(q, links)[:, :, :3, 3]
    joints = np.repeat(p[:, :1], 21, axis=1)
    joints[:, list(PALM_HUMAN)] = p[:, :5]
    joints[:, list(FINGERTIP_HUMAN)] = p[:, 5:10]
    joints[:, list(spec.keypoint_human)] = p[:, 10:]
    return joints


def row(res: Retargeted) -> dict:
    tip = res.tip_errors() * 1000
    out = retarget_metrics(res.robot_tips, res.human_tips, res.robot_keypoints, res.human_keypoints, valid=res.valid)
    inr = tip[res.in_range]
    out.update({
        "tip_err_mm_median_in_range": float(np.median(inr)) if inr.size else None,
        "tip_err_mm_median_per_finger": [round(float(v), 2) for v in np.nanmedian(tip, axis=0)],
        "in_range_share_per_finger": [round(float(v), 3) for v in res.in_range[res.valid].mean(axis=0)],
        "frames": int(len(tip)), "fps": len(tip) / res.seconds,
    })
    return out


def summarise(rows: list[dict]) -> dict:
    keys = ("tip_err_mm_median", "keypoint_err_mm_median", "tip_err_mm_median_in_range", "fps")
    out = {k: round(float(np.mean([r[k] for r in rows if r[k] is not None])), 3) for k in keys}
    out["fps_min"] = round(float(min(r["fps"] for r in rows)), 1)
    out["tip_err_mm_median_per_finger"] = np.round(np.mean([r["tip_err_mm_median_per_finger"] for r in rows], 0),
                                                   2).tolist()
    out["in_range_share_per_finger"] = np.round(np.mean([r["in_range_share_per_finger"] for r in rows], 0),
                                                3).tolist()
    out["sequences"] = len(rows)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_set_arguments(ap, "robot")
    ap.set_defaults(data=Path("/tmp/bench_track"))
    ap.add_argument("--per-sequence", action="store_true")
    args = ap.parse_args()
    cfg = build_section(RobotConfig, compose(args.override), "robot")
    spec = robot_hand("inspire_right" if cfg.hand == "auto" else cfg.hand)
    rows: dict[str, list[dict]] = {"gt": [], "estimator": [], "reachable": []}
    for i, s in enumerate(args.sequences):
        name, motion = s.split(":")
        seq = sequence(args.data, name, motion, False, args.seed + i, args.frames)
        cam = np.load(seq / "gt" / "camera_poses.npy")
        gt = to_world(cam, np.load(seq / "gt" / "hand_joints.npy"))
        est = np.load(seq / "hand" / "estimates.npz")
        for case, joints, valid in (("gt", gt, np.ones(len(gt), bool)),
                                    ("estimator", to_world(cam, est["joints"]), est["valid"].astype(bool)),
                                    ("reachable", reachable_hand(spec, len(gt), np.random.default_rng(args.seed + i)),
                                     np.ones(len(gt), bool))):
            r = row(retarget(joints, valid, spec, cfg.retarget))
            r["sequence"] = seq.name
            rows[case].append(r)
    out = {"bench": "retarget", "robot_hand": spec.name, "frames": args.frames,
           "cases": {c: summarise(r) for c, r in rows.items()},
           "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    if args.per_sequence:
        out["rows"] = rows
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
