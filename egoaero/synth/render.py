"""SAPIEN rendering of the synthetic scene: table, distractors, target object, the rigid-part hand, an optional
occluder; colour, depth and per-entity segmentation from one pinhole camera.

On machines without a GPU this runs on Mesa's lavapipe (see README: SAPIEN needs Mesa >= 24).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from egoaero.geometry import so3

# SAPIEN's camera entity looks along +x with z up; OpenCV's looks along +z with y down. Columns: SAPIEN's camera
# axes written in OpenCV camera coordinates.
_SAPIEN_AXES_IN_CV = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def _sapien():
    try:
        import sapien
    except ImportError as err:  # pragma: no cover - sapien is a core dependency
        raise RuntimeError("synthetic rendering needs sapien: run `make setup` (pip install sapien==3.0.3)") from err
    return sapien


def _pose(T: np.ndarray):
    sapien = _sapien()
    q = so3.quaternion_from_matrix(T[:3, :3])  # (w, x, y, z)
    return sapien.Pose(T[:3, 3].astype(np.float32), q.astype(np.float32))


@dataclass(frozen=True)
class Frame:
    """One rendered frame: rgb (H,W,3) uint8, depth (H,W) float32 metres (0 = nothing), segmentation (H,W)
    int32 entity ids (see `Renderer.ids`)."""

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray


class Renderer:
    """A SAPIEN scene holding textured meshes whose poses are set per frame."""

    def __init__(self, width: int, height: int, K: np.ndarray, ambient: float) -> None:
        sapien = _sapien()
        try:
            self.scene = sapien.Scene()
        except RuntimeError as err:
            raise RuntimeError(
                "SAPIEN found no Vulkan rendering device; on a CPU-only Debian machine run "
                "`sudo scripts/setup_system.sh` (installs Mesa >= 24 lavapipe)"
            ) from err
        self.scene.set_ambient_light([ambient] * 3)
        self.scene.add_directional_light([0.3, 0.4, -1.0], [0.9, 0.9, 0.85], shadow=False)
        self.scene.add_directional_light([-0.5, -0.2, -0.6], [0.35, 0.35, 0.4], shadow=False)
        # The pictures read below (Position, Segmentation) are the "default" shader's, in float32. Set here, not
        # assumed: the shader and picture formats are process-global, and a ManiSkill env that renders (evaluate
        # with policy.video) switches them to its "minimal" pack, which has no "Position".
        sapien.render.set_camera_shader_dir("default")
        for picture in ("Color", "ColorRaw", "PositionSegmentation"):
            sapien.render.set_picture_format(picture, "r32g32b32a32sfloat")
        self.camera = self.scene.add_camera("head", width, height, 1.0, 0.05, 10.0)
        self.camera.set_focal_lengths(float(K[0, 0]), float(K[1, 1]))
        self.camera.set_principal_point(float(K[0, 2]), float(K[1, 2]))
        self.entities: dict[str, object] = {}

    def add_mesh(self, name: str, mesh: trimesh.Trimesh, colour: tuple[float, float, float] | None = None,
                 uv: np.ndarray | None = None, texture: np.ndarray | None = None, roughness: float = 0.7) -> int:
        """Add a mesh (its own frame, metres) as an entity; returns its segmentation id."""
        sapien = _sapien()
        material = sapien.render.RenderMaterial(base_color=[*(colour or (1.0, 1.0, 1.0)), 1.0],
                                                roughness=roughness, specular=0.2)
        if texture is not None:
            rgba = np.concatenate([texture, np.full((*texture.shape[:2], 1), 255, np.uint8)], axis=2)
            material.base_color_texture = sapien.render.RenderTexture2D(np.ascontiguousarray(rgba), "R8G8B8A8Unorm",
                                                                        srgb=True)
        uvs = np.zeros((len(mesh.vertices), 2), np.float32) if uv is None else uv.astype(np.float32)
        shape = sapien.render.RenderShapeTriangleMesh(
            np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32),
            np.asarray(mesh.vertex_normals, np.float32), uvs, material)
        return self._add_entity(name, shape)

    def add_capsule(self, name: str, radius: float, half_length: float, colour: tuple[float, float, float]) -> int:
        sapien = _sapien()
        material = sapien.render.RenderMaterial(base_color=[*colour, 1.0], roughness=0.8)
        return self._add_entity(name, sapien.render.RenderShapeCapsule(radius, half_length, material))

    def _add_entity(self, name: str, shape) -> int:
        """An entity holding one render shape; returns its segmentation id."""
        sapien = _sapien()
        body = sapien.render.RenderBodyComponent()
        body.attach(shape)
        entity = sapien.Entity()
        entity.set_name(name)
        entity.add_component(body)
        self.scene.add_entity(entity)
        self.entities[name] = entity
        return int(entity.per_scene_id)

    def set_pose(self, name: str, pose_world: np.ndarray) -> None:
        self.entities[name].set_pose(_pose(pose_world))

    def render(self, camera_to_world: np.ndarray) -> Frame:
        """Render from an OpenCV camera-to-world pose (4,4)."""
        t = camera_to_world.copy()
        t[:3, :3] = camera_to_world[:3, :3] @ _SAPIEN_AXES_IN_CV
        self.camera.entity.set_pose(_pose(t))
        self.scene.update_render()
        self.camera.take_picture()
        rgb = self.camera.get_picture("Color")[..., :3]
        position = self.camera.get_picture("Position")
        seg = self.camera.get_picture("Segmentation")[..., 1].astype(np.int32)
        depth = -position[..., 2]
        depth[(position[..., 3] >= 1.0) | (depth <= 0)] = 0.0
        return Frame(rgb=(np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8), depth=depth.astype(np.float32),
                     segmentation=seg)
