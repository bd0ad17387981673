"""Coarse-to-fine object mesh without CAD: the neural object field's zero level set (or the TSDF baseline) from
the tracker's keyframes, cleaned; optionally a finer external mesh aligned onto it; a convex decomposition for
simulation. All meshes in the canonical object frame, metres."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import coacd
import numpy as np
import trimesh

from egoaero.geometry import se3, so3
from egoaero.geometry.camera import backproject
from egoaero.object.tsdf import TSDFVolume
from egoaero.recon.align import AlignConfig, AlignResult, align_similarity
from egoaero.recon.mirror import Mirror
from egoaero.recon.neural_field import NeuralFieldConfig, NeuralObjectField, View, extract_mesh
from egoaero.recon.support import SupportConfig, table_support
from egoaero.recon.symmetry import Revolution
from egoaero.recon.tube import Tube

# "cad" is no reconstruction: the oracle mesh of gt/ with the oracle poses (tracker.method=gt), the paper's
# "with object CAD" row (egoaero.pipeline.reconstruct_object)
METHODS = ("neural", "tsdf", "cad")
REFINERS = ("none", "mesh_file")


@dataclass(frozen=True)
class TsdfBaselineConfig:
    """conf/recon/default.yaml `tsdf` (recon.method=tsdf)."""

    voxel_size: float = 0.002
    truncation: float = 0.008
    extent_factor: float = 1.6     # cube side = this x the observed points' extent


@dataclass(frozen=True)
class DecompositionConfig:
    """coacd parameters (conf/recon/default.yaml `coacd`); recorded next to the parts."""

    threshold: float = 0.08
    max_convex_hull: int = 16
    seed: int = 0


@dataclass(frozen=True)
class ReconConfig:
    method: str = "neural"
    refine: str = "none"
    refine_mesh: str = ""          # recon.refine=mesh_file: path of the external (e.g. SAM3D) mesh
    mesh_resolution: int = 96      # marching-cubes grid of the neural field, per axis
    frame_stride: int = 0          # besides the keyframes, every Nth tracked frame (0: keyframes only)
    view_margin_px: int = 160      # crop margin around the object in each view
    neural: NeuralFieldConfig = field(default_factory=NeuralFieldConfig)
    support: SupportConfig = field(default_factory=SupportConfig)
    tsdf: TsdfBaselineConfig = field(default_factory=TsdfBaselineConfig)
    align: AlignConfig = field(default_factory=AlignConfig)
    coacd: DecompositionConfig = field(default_factory=DecompositionConfig)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"recon.method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.refine not in REFINERS:
            raise ValueError(f"recon.refine must be one of {', '.join(REFINERS)}, got {self.refine!r}")
        if self.refine == "mesh_file" and not self.refine_mesh:
            raise ValueError("recon.refine=mesh_file needs recon.refine_mesh=PATH (the external mesh file)")


def clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The largest connected component (by surface area), merged vertices, consistent outward normals."""
    mesh = mesh.copy()
    mesh.merge_vertices()
    parts = mesh.split(only_watertight=False)
    if len(parts) > 1:
        mesh = max(parts, key=lambda m: m.area)
    trimesh.repair.fix_normals(mesh)
    return mesh


def mesh_stats(mesh: trimesh.Trimesh) -> dict[str, Any]:
    """Volume (m^3, watertight meshes only), extents (m), watertightness, sizes."""
    return {"watertight": bool(mesh.is_watertight),
            "volume_m3": float(mesh.volume) if mesh.is_watertight else None,
            "extents_m": [float(x) for x in mesh.extents],
            "vertices": int(len(mesh.vertices)), "faces": int(len(mesh.faces))}


def coarse_mesh(views: list[View], cfg: ReconConfig) -> tuple[trimesh.Trimesh, dict[str, Any]]:
    """M_coarse from the keyframe views by the configured method, cleaned; plus what the method reports. Both
    methods get the views without the table pixels a mask bled onto (egoaero.recon.support)."""
    planes, views = table_support(views, cfg.support)
    if cfg.method == "neural":
        fieldn = NeuralObjectField.fit(views, cfg.neural, planes)
        mesh = extract_mesh(fieldn, cfg.mesh_resolution)
        info: dict[str, Any] = {"losses": fieldn.losses, "support_planes": len(planes),
                                "pose_refinement": _corrections(views, fieldn.view_poses),
                                "symmetry": _symmetry(fieldn.symmetry), "tube": _tube(fieldn.tube)}
    else:
        mesh, info = _tsdf_mesh(views, cfg.tsdf), {}
    if mesh is None or len(mesh.faces) == 0:
        raise ValueError(f"recon.method={cfg.method}: the keyframes gave no surface")
    return clean(mesh), info


def _tube(tube: Tube | None) -> dict[str, Any] | None:
    """What the tube prior found, or None where it was not used."""
    if tube is None:
        return None
    return {"circles": len(tube.radii), "seed_share": round(tube.share, 3), "points": len(tube.completion),
            "radius_mm_median": round(float(np.median(tube.radii)) * 1e3, 2)}


def _symmetry(prior: Revolution | Mirror | None) -> dict[str, Any] | None:
    """What the symmetry prior found (canonical frame), or None where it was not used."""
    if prior is None:
        return None
    if isinstance(prior, Mirror):
        return {"kind": "mirror", "plane_normals": np.round(prior.plane_normals, 4).tolist(),
                "plane_offsets_m": np.round(prior.plane_offsets, 5).tolist(),
                "support": np.round(prior.support, 3).tolist(), "points": len(prior.completion)}
    return {"kind": "sphere" if prior.radius is not None else "revolution",
            "axis": np.round(prior.axis, 4).tolist(), "origin_m": np.round(prior.origin, 5).tolist(),
            "inlier_share": round(float(prior.inliers.mean()), 3), "spread_mm": round(prior.rms_mm, 2),
            "points": len(prior.completion),
            "sphere_radius_m": None if prior.radius is None else round(prior.radius, 5)}


def _corrections(views: list[View], refined: np.ndarray) -> dict[str, float]:
    """How far the joint refinement moved the keyframe poses: mean and max rotation (deg) and translation of
    the object's origin (mm)."""
    before = np.stack([v.pose for v in views])
    rot = np.degrees(so3.angle(np.swapaxes(before[:, :3, :3], 1, 2) @ refined[:, :3, :3]))
    trans = 1e3 * np.linalg.norm(refined[:, :3, 3] - before[:, :3, 3], axis=1)
    return {"rot_deg_mean": round(float(rot.mean()), 3), "rot_deg_max": round(float(rot.max()), 3),
            "trans_mm_mean": round(float(trans.mean()), 3), "trans_mm_max": round(float(trans.max()), 3)}


def observed_points(views: list[View]) -> np.ndarray:
    """(N,3) the views' object depth pixels in the canonical object frame, metres."""
    return np.concatenate([se3.transform_points(se3.inverse(v.pose), backproject(v.depth, v.K, v.object_mask)[0])
                           for v in views])


def _tsdf_mesh(views: list[View], cfg: TsdfBaselineConfig) -> trimesh.Trimesh | None:
    """The baseline: the keyframes fused into a TSDF volume (egoaero.object.tsdf), marching cubes of what was
    observed (it cannot fill what no view saw)."""
    cloud = observed_points(views)
    lo, hi = np.percentile(cloud, 1, axis=0), np.percentile(cloud, 99, axis=0)
    extent = cfg.extent_factor * float((hi - lo).max())
    volume = TSDFVolume.around(0.5 * (lo + hi), extent, cfg.voxel_size, cfg.truncation, max_dims=256)
    for v in views:
        volume.integrate(v.depth, v.K, v.pose, v.object_mask, v.hand_mask)
    return volume.extract_mesh()


def refine(coarse: trimesh.Trimesh, cfg: ReconConfig) -> tuple[trimesh.Trimesh, AlignResult | None]:
    """M_O: the external mesh aligned onto M_coarse by a similarity (recon.refine=mesh_file), else M_coarse."""
    if cfg.refine == "none":
        return coarse, None
    path = Path(cfg.refine_mesh)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: recon.refine_mesh names no file (expected a mesh: .obj/.ply/.glb)")
    external = trimesh.load(str(path), force="mesh")
    if not isinstance(external, trimesh.Trimesh) or len(external.faces) == 0:
        raise ValueError(f"{path}: not a triangle mesh")
    rng_seed = cfg.align.seed
    source = np.asarray(external.sample(cfg.align.samples, seed=rng_seed))
    target = np.asarray(coarse.sample(cfg.align.samples, seed=rng_seed + 1))
    result = align_similarity(source, target, cfg.align)
    aligned = external.copy()
    aligned.apply_transform(result.transform.matrix())
    return clean(aligned), result


def decompose(mesh: trimesh.Trimesh, cfg: DecompositionConfig) -> list[trimesh.Trimesh]:
    """Convex parts for simulation (coacd)."""
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
                            threshold=cfg.threshold, max_convex_hull=cfg.max_convex_hull, seed=cfg.seed)
    return [trimesh.Trimesh(v, f, process=True) for v, f in parts]
