"""The synthetic egocentric demo generator: scene -> grasp -> motion -> head camera -> render -> sensor -> files.

`SynthPipeline.run()` reads as the method; every tunable lives in `SynthConfig` (filled from conf/synth/).
Deterministic for a seed: every random choice draws from named child streams of one SeedSequence, so adding a
draw to one concern (say, sensor noise) does not change another (say, the grasp).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np

from egoaero.geometry import se3
from egoaero.geometry.surface import SurfaceSamples
from egoaero.hand.model import HandShape, OpenHand
from egoaero.hand.skeleton import FINGERS
from egoaero.io import HandEstimates, SequenceMeta, SequenceWriter
from egoaero.synth.camera_path import HeadMotion, head_trajectory
from egoaero.synth.estimator import EstimatorNoise, estimate_hand
from egoaero.synth.grasp import synthesize_grasp
from egoaero.synth.masks import bleed_hand, ragged
from egoaero.synth.motions import MOTIONS, PHASE_NAMES, plan_motion
from egoaero.synth.objects import OBJECT_NAMES, SynthObject, load_user_object, make_object
from egoaero.synth.render import Renderer
from egoaero.synth.sensor import DepthNoise, apply_depth_noise, apply_rgb_noise
from egoaero.synth.texture import wood_texture

_SKIN = (0.86, 0.64, 0.52)
_SLEEVE = (0.25, 0.3, 0.45)


@dataclass(frozen=True)
class HardMode:
    """What `--hard` adds: a full occlusion stretch, imperfect masks, larger rotations (motions)."""

    occlusion_frames: int  # frames in which the object is completely hidden
    ragged_px: int
    bleed_px: int
    missed_mask_frames: int


@dataclass(frozen=True)
class SynthConfig:
    width: int
    height: int
    fps: float
    focal: float  # pixels; fx = fy
    frames: int
    contact_gap: float  # metres: a finger stops closing this close to the surface
    palm_clearance: float
    contact_threshold: float  # metres: gt contacts = pad within this distance during the grasp
    distractors: tuple[int, int]
    rgb_noise: float
    ambient: float
    head: HeadMotion
    depth: DepthNoise
    estimator: EstimatorNoise
    hard: HardMode
    surface_samples: int = 20000

    @staticmethod
    def from_mapping(cfg: dict[str, Any]) -> SynthConfig:
        """Build from the `synth` section of params.yaml (a plain dict)."""
        def tup(v: Any) -> tuple:
            return tuple(v)

        return SynthConfig(
            width=int(cfg["width"]), height=int(cfg["height"]), fps=float(cfg["fps"]), focal=float(cfg["focal"]),
            frames=int(cfg["frames"]), contact_gap=float(cfg["contact_gap"]),
            palm_clearance=float(cfg["palm_clearance"]), contact_threshold=float(cfg["contact_threshold"]),
            distractors=tup(cfg["distractors"]), rgb_noise=float(cfg["rgb_noise"]), ambient=float(cfg["ambient"]),
            head=HeadMotion(**{k: tup(v) if isinstance(v, list) else v for k, v in cfg["head"].items()}),
            depth=DepthNoise(**cfg["depth"]),
            estimator=EstimatorNoise(**{k: tup(v) if isinstance(v, list) else v for k, v in cfg["estimator"].items()}),
            hard=HardMode(**cfg["hard"]),
            surface_samples=int(cfg.get("surface_samples", 20000)),
        )


@dataclass
class SynthReport:
    """What a generation run measured (printed as JSON by `egoaero synth`)."""

    path: str
    object: str
    motion: str
    seed: int
    hard: bool
    frames: int
    seconds: float
    seconds_per_frame: float
    bytes: int
    bytes_per_100_frames: float
    render_seconds: float
    write_seconds: float
    max_hand_occlusion: float  # largest fraction of the object's silhouette hidden by the hand while grasped
    hidden_frames: int  # frames with the object fully hidden
    object_rotation_deg: float
    extras: dict[str, float] = field(default_factory=dict)


def _streams(seed: int) -> dict[str, np.random.Generator]:
    names = ("object", "hand", "grasp", "scene", "motion", "camera", "sensor", "estimator", "masks")
    children = np.random.SeedSequence(seed).spawn(len(names))
    return {n: np.random.default_rng(c) for n, c in zip(names, children)}


def _silhouette(mesh_vertices_cam: np.ndarray, faces: np.ndarray, K: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Unoccluded silhouette (H,W) bool of a mesh in the camera frame (all faces in front of the camera)."""
    w, h = size
    z = mesh_vertices_cam[:, 2]
    sil = np.zeros((h, w), np.uint8)
    front = np.all(z[faces] > 0.05, axis=1)
    if not front.any():
        return sil.astype(bool)
    uv = (mesh_vertices_cam[:, :2] / z[:, None]) * np.array([K[0, 0], K[1, 1]]) + K[:2, 2]
    tris = np.round(uv[faces[front]] * 4).astype(np.int32)  # 2 bits of sub-pixel precision
    cv2.fillPoly(sil, list(tris), 1, lineType=cv2.LINE_8, shift=2)
    return sil.astype(bool)


def _per_frame(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Frame t's pose applied to frame t's points: (T,4,4) x (T,N,3) -> (T,N,3)."""
    return np.einsum("tij,tnj->tni", T[:, :3, :3], points) + T[:, None, :3, 3]


def _task_text(obj: str, motion: str) -> str:
    return {"pick_place": f"pick up the {obj} and place it somewhere else on the table",
            "pour": f"pick up the {obj} and pour from it", "push": f"slide the {obj} along the table"}[motion]


class SynthPipeline:
    """Generates one synthetic egocentric RGB-D demo with ground truth."""

    def __init__(self, config: SynthConfig, seed: int, motion: str, hard: bool,
                 object_name: str | None = None, mesh_path: Path | None = None) -> None:
        if motion not in MOTIONS:
            raise KeyError(f"unknown motion '{motion}'; built-in motions: {', '.join(MOTIONS)}")
        if (object_name is None) == (mesh_path is None):
            raise ValueError("give exactly one of an object name or a mesh path")
        if object_name is not None and object_name not in OBJECT_NAMES:
            raise KeyError(f"unknown object '{object_name}'; built-in objects: {', '.join(OBJECT_NAMES)}")
        self.cfg, self.seed, self.motion, self.hard = config, seed, motion, hard
        self.object_name, self.mesh_path = object_name, mesh_path

    def run(self, out: Path, progress: Callable[[int, int], None] | None = None, overwrite: bool = False) -> SynthReport:
        t0 = time.perf_counter()
        cfg, rng = self.cfg, _streams(self.seed)
        obj = (make_object(self.object_name, rng["object"]) if self.object_name
               else load_user_object(Path(self.mesh_path), rng["object"]))
        hand = OpenHand(HandShape(scale=float(rng["hand"].uniform(0.92, 1.06))))
        surface = SurfaceSamples.from_mesh(obj.mesh, cfg.surface_samples, rng["grasp"])
        grasp = synthesize_grasp(hand, obj.grasp, surface, rng["grasp"], cfg.contact_gap, cfg.palm_clearance)
        obj0, travel = self._initial_pose_and_travel(obj, rng["scene"])
        plan = plan_motion(self.motion, cfg.frames, obj0, grasp, travel, rng["motion"], self.hard)
        # Gaze: between the workspace centre and the (slowly followed) object, a little above the table.
        centre = obj.mesh.bounds.mean(axis=0)
        obj_centres = np.einsum("tij,j->ti", plan.object_poses[:, :3, :3], centre) + plan.object_poses[:, :3, 3]
        workspace = obj0[:3, 3] + 0.5 * np.array([travel[0], travel[1], 0.0]) + np.array([0.0, 0.0, 0.08])
        follow = np.copy(obj_centres)
        for i in range(1, len(follow)):
            follow[i] = 0.85 * follow[i - 1] + 0.15 * obj_centres[i]
        gaze = 0.5 * workspace + 0.5 * follow
        cameras, head_info = head_trajectory(rng["camera"], cfg.frames, cfg.fps, gaze, cfg.head)
        K = np.array([[cfg.focal, 0, (cfg.width - 1) / 2], [0, cfg.focal, (cfg.height - 1) / 2], [0, 0, 1.0]])

        renderer = Renderer(cfg.width, cfg.height, K, cfg.ambient)
        ids = self._build_scene(renderer, obj, hand, rng["scene"], obj0, travel)
        world_to_cam = se3.inverse(cameras)
        hand_state = hand.forward(plan.hand_poses, plan.hand_rotvecs)  # world frame
        occluder = self._occluder_schedule(plan, cameras, obj, rng["masks"]) if self.hard else {}
        missed = set()
        if self.hard:
            missed = set(rng["masks"].choice(cfg.frames, size=min(cfg.hard.missed_mask_frames, cfg.frames),
                                             replace=False).tolist())
        hand_parts = [f"hand_{b}" for b in range(len(hand.bone_meshes()))]

        meta = SequenceMeta(fps=cfg.fps, depth_scale=0.001, task=_task_text(obj.name, self.motion), hand="right",
                            source=f"egoaero synth seed={self.seed} object={obj.name} motion={self.motion}"
                                   f"{' hard' if self.hard else ''}")
        visibility = np.zeros(cfg.frames)
        occlusion_by_hand = np.zeros(cfg.frames)
        render_s = write_s = 0.0
        with SequenceWriter(out, meta, overwrite=overwrite) as writer:
            writer.write_K(K)
            for t in range(cfg.frames):
                renderer.set_pose("object", plan.object_poses[t])
                for b, name in enumerate(hand_parts):
                    renderer.set_pose(name, hand_state.bone_transforms[t, b])
                if self.hard:
                    renderer.set_pose("occluder", occluder.get(t, _PARKED))
                r0 = time.perf_counter()
                frame = renderer.render(cameras[t])
                render_s += time.perf_counter() - r0
                obj_mask = frame.segmentation == ids["object"]
                hand_mask = np.isin(frame.segmentation, ids["hand"])
                sil = _silhouette(se3.transform_points(world_to_cam[t] @ plan.object_poses[t], obj.mesh.vertices),
                                  obj.mesh.faces, K, (cfg.width, cfg.height))
                area = max(int(sil.sum()), 1)
                visibility[t] = min(obj_mask.sum() / area, 1.0)
                occlusion_by_hand[t] = (sil & hand_mask).sum() / area
                depth = apply_depth_noise(frame.depth, cfg.depth, rng["sensor"])
                rgb = apply_rgb_noise(frame.rgb, cfg.rgb_noise, rng["sensor"])
                given_obj, given_hand = obj_mask, hand_mask
                if self.hard:
                    given_obj = bleed_hand(ragged(obj_mask, rng["masks"], cfg.hard.ragged_px), hand_mask,
                                           cfg.hard.bleed_px)
                    given_hand = ragged(hand_mask, rng["masks"], cfg.hard.ragged_px)
                w0 = time.perf_counter()
                stem = f"{t:06d}"
                writer.write_frame(stem, rgb, depth)
                if t not in missed:
                    writer.write_mask("object", stem, given_obj)
                writer.write_mask("hand", stem, given_hand)
                write_s += time.perf_counter() - w0
                if progress:
                    progress(t + 1, cfg.frames)
            hand_to_cam = world_to_cam @ plan.hand_poses
            est = estimate_hand(hand, hand_to_cam, plan.hand_rotvecs, cfg.estimator, rng["estimator"])
            writer.write_hand_estimates(HandEstimates(joints=est.joints, valid=est.valid,
                                                      vertices=est.vertices.astype(np.float64)))
            self._write_gt(writer, cameras, world_to_cam, plan, hand, hand_state, obj, surface, visibility,
                           hand_to_cam, obj0)
            writer.write_gt("object_visibility", visibility)
        seconds = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in Path(out).rglob("*") if p.is_file())
        grasped = plan.grasped
        return SynthReport(
            path=str(out), object=obj.name, motion=self.motion, seed=self.seed, hard=self.hard, frames=cfg.frames,
            seconds=round(seconds, 3), seconds_per_frame=round(seconds / cfg.frames, 4), bytes=size,
            bytes_per_100_frames=round(size * 100 / cfg.frames), render_seconds=round(render_s, 3),
            write_seconds=round(write_s, 3),
            max_hand_occlusion=round(float(occlusion_by_hand[grasped].max() if grasped.any() else 0.0), 3),
            hidden_frames=int((visibility < 0.01).sum()), object_rotation_deg=round(plan.rotation_deg, 1),
            extras={**head_info, "depth_bias_m": round(est.depth_bias, 4)},
        )

    # --- pieces -----------------------------------------------------------------------------------------------

    def _initial_pose_and_travel(self, obj: SynthObject, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Object-to-world start pose on the table and its planar displacement (metres)."""
        psi = rng.uniform(-0.5, 0.5)
        # Side grasps: the hand comes from the person's right (-y) so the approach is world +y, rotated by psi;
        # top grasps: fingers point away from the person (world +x).
        yaw = psi if obj.grasp.kind == "side" else psi - np.pi / 2
        pose = np.eye(4)
        pose[:3, :3] = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        pose[:3, 3] = [rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.0]
        if self.motion == "pour":
            length, ang = rng.uniform(0.0, 0.05), rng.uniform(-np.pi, np.pi)
        else:
            length = rng.uniform(0.10, 0.18)
            ang = rng.uniform(np.pi / 3, 2 * np.pi / 3) * rng.choice([-1, 1])  # mostly sideways on the table
        return pose, np.array([np.cos(ang), np.sin(ang)]) * length

    def _build_scene(self, renderer: Renderer, obj: SynthObject, hand: OpenHand, rng: np.random.Generator,
                     obj0: np.ndarray, travel: np.ndarray) -> dict[str, Any]:
        import trimesh

        table = trimesh.creation.box(extents=[1.4, 1.0, 0.04])
        table.apply_translation([0.05, 0.0, -0.02])
        table_uv = (table.vertices[:, :2] - table.vertices[:, :2].min(0)) / 0.35  # texture repeats every 35 cm
        renderer.add_mesh("table", table, uv=table_uv, texture=wood_texture(rng))
        floor = trimesh.creation.box(extents=[6, 6, 0.02])
        floor.apply_translation([0, 0, -0.76])
        renderer.add_mesh("floor", floor, colour=(0.45, 0.45, 0.48))
        wall = trimesh.creation.box(extents=[0.02, 6, 3])
        wall.apply_translation([1.2, 0, 0.5])
        renderer.add_mesh("wall", wall, colour=tuple(rng.uniform(0.5, 0.9, 3)))
        ids: dict[str, Any] = {"object": renderer.add_mesh("object", obj.mesh, uv=obj.uv, texture=obj.texture,
                                                           roughness=0.9 if obj.low_texture else 0.6)}
        # Distractors: other built-in objects, kept clear of the object's start, path and end.
        others = [n for n in OBJECT_NAMES if n != obj.name]
        count = int(rng.integers(self.cfg.distractors[0], self.cfg.distractors[1] + 1))
        path = [obj0[:3, 3][:2] + travel * s for s in np.linspace(0, 1, 6)]
        placed: list[np.ndarray] = []
        for k, name in enumerate(rng.choice(others, size=count, replace=False)):
            d = make_object(str(name), rng)
            for _ in range(200):
                p = np.array([rng.uniform(-0.10, 0.30), rng.uniform(-0.32, 0.32)])
                if min(np.linalg.norm(p - q) for q in path) > 0.20 and all(np.linalg.norm(p - q) > 0.14 for q in placed):
                    break
            placed.append(p)
            yaw = rng.uniform(-np.pi, np.pi)
            pose = np.eye(4)
            pose[:3, :3] = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
            pose[:3, 3] = [p[0], p[1], 0.0]
            renderer.add_mesh(f"distractor_{k}", d.mesh, uv=d.uv, texture=d.texture)
            renderer.set_pose(f"distractor_{k}", pose)
        skin = tuple(np.clip(np.array(_SKIN) * rng.uniform(0.8, 1.1), 0, 1))
        ids["hand"] = [renderer.add_mesh(f"hand_{b}", part, colour=skin, roughness=0.8)
                       for b, part in enumerate(hand.bone_meshes())]
        if self.hard:
            ids["occluder"] = renderer.add_capsule("occluder", self._occluder_radius(obj), 0.16, _SLEEVE)
            renderer.set_pose("occluder", _PARKED)
        renderer.set_pose("table", np.eye(4))
        return ids

    def _occluder_radius(self, obj: SynthObject) -> float:
        # Placed at ~40% of the camera-object distance, a radius of 0.4 R covers the object's bounding sphere R;
        # the margin covers the object's motion while hidden.
        radius = float(np.linalg.norm(obj.mesh.bounds[1] - obj.mesh.bounds[0]) / 2)
        return 0.4 * radius * 1.6 + 0.02

    def _occluder_schedule(self, plan, cameras: np.ndarray, obj: SynthObject,
                           rng: np.random.Generator) -> dict[int, np.ndarray]:
        """Occluder (the other forearm) poses: slides in, hides the object fully for a stretch, slides out."""
        manip = np.flatnonzero(plan.grasped)
        n_hidden = min(self.cfg.hard.occlusion_frames, max(len(manip) // 2, 1))
        start = int(manip[0] + (len(manip) - n_hidden) * rng.uniform(0.3, 0.6))
        ramp = 5
        centre_obj = obj.mesh.bounds.mean(axis=0)
        schedule: dict[int, np.ndarray] = {}
        side = rng.choice([-1.0, 1.0])
        for t in range(max(start - ramp, 0), min(start + n_hidden + ramp, len(cameras))):
            if t < start:
                s = (start - t) / ramp
            elif t >= start + n_hidden:
                s = (t - (start + n_hidden) + 1) / ramp
            else:
                s = 0.0
            cam = cameras[t]
            target = plan.object_poses[t][:3, :3] @ centre_obj + plan.object_poses[t][:3, 3]
            eye = cam[:3, 3]
            p = eye + 0.4 * (target - eye) + cam[:3, 0] * side * 0.35 * s
            pose = np.eye(4)
            # Capsule axis along the camera's x (SAPIEN capsules extend along their local x).
            pose[:3, :3] = cam[:3, :3]
            pose[:3, 3] = p
            schedule[t] = pose
        return schedule

    def _write_gt(self, writer: SequenceWriter, cameras, world_to_cam, plan, hand: OpenHand, hand_state, obj,
                  surface: SurfaceSamples, visibility, hand_to_cam, obj0) -> None:
        cfg = self.cfg
        writer.write_gt("camera_poses", cameras)
        writer.write_gt("object_poses", world_to_cam @ plan.object_poses)
        writer.write_gt_mesh(obj.mesh)
        writer.write_gt("hand_joints", _per_frame(world_to_cam, hand_state.joints))
        writer.write_gt("hand_vertices", _per_frame(world_to_cam, hand_state.vertices)
                        .astype(np.float32))
        contacts = np.zeros((cfg.frames, 5), bool)
        obj_inv = se3.inverse(plan.object_poses)
        for t in np.flatnonzero(plan.phase >= 1):
            local = se3.transform_points(obj_inv[t], hand_state.vertices[t])
            sd = surface.signed_distance(local).distance
            for f, finger in enumerate(FINGERS):
                contacts[t, f] = sd[hand.regions.pad_vertices(finger)].min() < cfg.contact_threshold
        writer.write_gt("contacts", contacts)
        writer.write_gt("hand_poses", hand_to_cam)
        writer.write_gt("hand_articulation", plan.hand_rotvecs)
        writer.write_gt("phase", plan.phase.astype(np.int8))
        writer.write_gt("grasped", plan.grasped)
        # Table frame (see DESIGN): z up out of the table, origin under the object's start, x toward the person.
        toward = cameras[0][:3, 3] - obj0[:3, 3]
        x = np.array([toward[0], toward[1], 0.0])
        x /= np.linalg.norm(x)
        table = np.eye(4)
        table[:3, :3] = np.stack([x, np.cross([0.0, 0.0, 1.0], x), [0.0, 0.0, 1.0]], axis=1)
        table[:3, 3] = [obj0[0, 3], obj0[1, 3], 0.0]
        writer.write_gt("table_pose", table[None])


_PARKED = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, -50.0], [0, 0, 0, 1.0]])
__all__ = ["PHASE_NAMES", "SynthConfig", "SynthPipeline", "SynthReport"]
