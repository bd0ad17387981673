"""A small complete sequence (5 frames, 64x48, masks, hand estimates, gt) written with SequenceWriter.

A uniquely named module (not conftest) so test modules can import it whatever other conftests pytest loads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from numpy.typing import NDArray

from egoaero.io import HandEstimates, SequenceMeta, SequenceWriter

T, W, H = 5, 64, 48
STEMS = [f"{i:06d}" for i in range(T)]
K = np.array([[60.5, 0.0, 31.75], [0.0, 61.25, 23.5], [0.0, 0.0, 1.0]])


def random_rotation(rng: np.random.Generator) -> NDArray[np.float64]:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def random_poses(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    poses = np.tile(np.eye(4), (n, 1, 1))
    for pose in poses:
        pose[:3, :3] = random_rotation(rng)
        pose[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return poses


@dataclass
class Truth:
    """What was written, to compare the read-back against."""

    path: Path
    meta: SequenceMeta
    rgb: NDArray[np.uint8]  # (T,H,W,3)
    depth: NDArray[np.float64]  # (T,H,W) metres as written, NaN / out-of-range included
    object_masks: NDArray[np.bool_]  # (T,H,W); frame 2 is a missed frame (no file)
    hand_masks: NDArray[np.bool_]  # (T,H,W)
    hand: HandEstimates
    gt: dict[str, NDArray[np.generic]]
    mesh: trimesh.Trimesh


def write_sequence(path: Path, seed: int = 0) -> Truth:
    rng = np.random.default_rng(seed)
    meta = SequenceMeta(fps=15.0, depth_scale=0.0005, task="pour water", hand="left", source="unit test")
    rgb = rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8)
    depth = rng.uniform(0.2, 2.0, (T, H, W))
    depth[:, :4] = 0.0
    depth[0, 10, 10] = np.nan
    depth[1, 11, 11] = 40.0  # 80000 units at 0.5 mm: beyond uint16, must read back as invalid
    yy, xx = np.mgrid[:H, :W]
    object_masks = np.stack([(xx - 20 - 3 * i) ** 2 + (yy - 24) ** 2 < 100 for i in range(T)])
    object_masks[2] = False
    hand_masks = np.stack([(xx > 40 + i) & (yy > 10) for i in range(T)])
    joints = rng.uniform(-0.3, 0.3, (T, 21, 3)) + [0.0, 0.0, 0.6]
    valid = np.array([True, False, True, True, True])
    joints[1] = np.nan  # estimators write NaN where they found no hand
    hand = HandEstimates(
        joints=joints,
        valid=valid,
        vertices=rng.normal(size=(T, 12, 3)),
        mano_pose=rng.normal(size=(T, 48)),
        mano_betas=rng.normal(size=(T, 10)),
        mano_transl=rng.normal(size=(T, 3)),
    )
    gt = {
        "camera_poses": random_poses(rng, T),
        "object_poses": random_poses(rng, T),
        "hand_joints": rng.normal(size=(T, 21, 3)),
        "hand_vertices": rng.normal(size=(T, 12, 3)),
        "contacts": rng.random((T, 5)) > 0.5,
        "table_plane": np.array([0.0, -1.0, 0.0, 0.4]),
    }
    mesh = trimesh.creation.box(extents=(0.05, 0.07, 0.12))
    with SequenceWriter(path, meta) as writer:
        writer.write_K(K)
        for i, stem in enumerate(STEMS):
            writer.write_frame(stem, rgb[i], depth[i])
            if i != 2:
                writer.write_mask("object", stem, object_masks[i])
            writer.write_mask("hand", stem, hand_masks[i])
        writer.write_hand_estimates(hand)
        for name, array in gt.items():
            writer.write_gt(name, array)
        writer.write_gt_mesh(mesh)
    return Truth(path, meta, rgb, depth, object_masks, hand_masks, hand, gt, mesh)

