"""EgoAeroTrack-v1: the ManiSkill task of one reconstructed demo (a task directory from build_task).

A table (top at z = 0, the demo's table frame), the reconstructed object (coacd convex parts, mass and friction
from task.json) and the floating Inspire hand. An episode replays the demo's time line: control runs at the demo's
frame rate and control step k is compared with reference frame k.

    load scene          table, object (visual mesh only when a renderer exists)
    initialize episode  the hand at the retargeted first frame, the object at its first reference pose plus the
                        configured noise, the object's friction drawn from the configured range
    observations        stage I (`stage="tracking"`): proprioception + the next `future_frames` reference targets
                        (human wrist pose, human keypoints, the retargeted joints); stage II (`stage="residual"`)
                        adds the object pose and velocity, its next reference poses, a basis-point shape code,
                        fingertip-object distances and fingertip contact forces
    evaluate            per-frame errors; fail when the hand (stage I), or also the object or a non-contact
                        penetration (stage II), exceeds its threshold; success when the last reference frame is
                        reached without failing
    reward              the paper's terms (appendix "Reward Definitions"), each logged in info["reward_terms"]

It runs with render_backend="none" (no GPU, no Vulkan); sim_backend comes from conf robot.env.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import sapien
import torch
import trimesh
from scipy.spatial import cKDTree

from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.pose import Pose
from mani_skill.utils.structs.types import SceneConfig, SimConfig

from egoaero.contact.gaps import batched_signed_distances
from egoaero.geometry.so3 import quaternion_from_matrix
from egoaero.geometry.surface import SurfaceSamples
from egoaero.io.task import Task, read_task
from egoaero.robot.config import EnvConfig
from egoaero.contact.regions import joint_fingers
from egoaero.robot.hand import FINGERTIP_HUMAN, robot_hand
from egoaero.robot.terms import (Measured, Reference, clip, non_contact_penetration, observation_extra,
                                 reward_terms, six_d, tracking_errors)
from egoaero.timeline import hold_nearest

ENV_ID = "EgoAeroTrack-v1"
STAGES = ("tracking", "residual")
_NEAR = 0.05  # metres: keypoints farther than this from every surface sample are "far" (+inf distance)


def _torch(x: Any) -> torch.Tensor:
    """A numpy array as a torch tensor sharing its memory (a tensor passes through; a read-only view, such as a
    broadcast, is copied: torch tensors are writable)."""
    if isinstance(x, torch.Tensor):
        return x
    return torch.from_numpy(np.ascontiguousarray(x) if x.flags.writeable else np.array(x))


class TaskReference:
    """The task's reference trajectories (T frames, table frame, invalid frames held) twice: `numpy` for the single
    CPU env's arithmetic and `torch` on the env's device (egoaero.robot.terms.Reference), plus the object's
    (T,4) wxyz quaternions (as ManiSkill) for resets."""

    def __init__(self, task: Task, device: torch.device) -> None:
        r = task.reference
        ov = r["object_valid"].astype(bool)
        hv = r["hand_valid"].astype(bool)
        if not ov.any() or not hv.any():
            raise ValueError(f"{task.root}: the task has no frame with a valid {'object' if not ov.any() else 'hand'}")
        obj = hold_nearest(r["object_poses"], ov).astype(np.float32)
        wrist = hold_nearest(r["wrist_poses"], hv).astype(np.float32)
        keypoints = hold_nearest(r["human_keypoints"], hv).astype(np.float32)
        contact = r["finger_contact"].astype(bool)
        T = task.frames
        arrays = {
            "object_pos": obj[:, :3, 3], "object_R": obj[:, :3, :3],
            "object_vel": (np.gradient(obj[:, :3, 3], axis=0) * task.fps).astype(np.float32),
            "wrist_pos": wrist[:, :3, 3], "wrist_R": wrist[:, :3, :3],
            "wrist_vel": (np.gradient(wrist[:, :3, 3], axis=0) * task.fps).astype(np.float32),
            "keypoints": keypoints, "tips": keypoints[:, :5],
            "robot_qpos": np.asarray(r["robot_qpos"], np.float32),
            "finger_contact": contact, "contact_weight": contact.astype(np.float32),
            "wrist_code": np.concatenate([wrist[:, :3, 3], six_d(wrist[:, :3, :3])], axis=-1),
            "object_code": np.concatenate([obj[:, :3, 3], six_d(obj[:, :3, :3])], axis=-1),
            "phase": (np.arange(T, dtype=np.float32) / max(T - 1, 1))[:, None],
        }
        self.T = T
        self.fps = task.fps
        self.numpy = Reference(**{k: np.ascontiguousarray(v) for k, v in arrays.items()})
        self.torch = Reference(**{k: torch.as_tensor(v, device=device) for k, v in vars(self.numpy).items()})
        self.object_quat = torch.as_tensor(quaternion_from_matrix(obj[:, :3, :3]).astype(np.float32), device=device)


@register_env(ENV_ID, max_episode_steps=100_000)
class EgoAeroTrackEnv(BaseEnv):
    """Track one reconstructed demo with a floating Inspire hand (see the module docstring)."""

    SUPPORTED_ROBOTS = ["floating_inspire_hand_right", "floating_inspire_hand_left"]
    SUPPORTED_REWARD_MODES = ("dense", "normalized_dense", "none")

    def __init__(self, *args, task_dir: str, stage: str = "tracking", config: EnvConfig | None = None,
                 early_termination: bool = True, random_start: bool = False, robot_uids: str | None = None,
                 **kwargs) -> None:
        if stage not in STAGES:
            raise ValueError(f"stage must be one of {', '.join(STAGES)}, got '{stage}'")
        self.task = read_task(task_dir)
        self.cfg = config or EnvConfig()
        self.stage = stage
        self.early_termination = early_termination  # off for evaluation: every rollout runs the whole reference
        # Reference-state initialization (training): each episode starts at a random frame of the clip, the hand
        # at its retargeted joints there and the object at its reference pose, so every phase is practised.
        self.random_start = random_start
        self.hand_spec = robot_hand(self.task.header["robot"]["hand"])
        self._control_freq = int(round(self.task.fps))
        self._residual = None
        self.ref: TaskReference | None = None  # the task-derived arrays: made at the first scene load, then kept
        kwargs.setdefault("sim_backend", self.cfg.sim_backend)
        super().__init__(*args, robot_uids=robot_uids or self.hand_spec.agent_uid, **kwargs)

    # --- configuration -------------------------------------------------------------------------------------------
    @property
    def _default_sim_config(self):
        scene = SceneConfig(contact_offset=self.cfg.contact_offset,
                            solver_position_iterations=self.cfg.solver_position_iterations)
        return SimConfig(sim_freq=self._control_freq * self.cfg.substeps, control_freq=self._control_freq,
                         scene_config=scene)

    @property
    def _default_sensor_configs(self):
        return []

    @property
    def _default_human_render_camera_configs(self):
        pose = sapien_utils.look_at([0.45, 0.35, 0.4], [0.0, 0.0, 0.08])
        return CameraConfig("render_camera", pose, 512, 512, 1.0, 0.01, 10)

    # --- scene ---------------------------------------------------------------------------------------------------
    def _load_agent(self, options: dict):
        # The root joints carry the pose relative to the task's root frame (egoaero.robot.retarget), where the
        # articulation is mounted.
        mount = np.asarray(self.task.header["robot"]["root_frame"], float)
        super()._load_agent(options, sapien.Pose(mount[:3, 3], quaternion_from_matrix(mount[None, :3, :3])[0]))

    def _load_scene(self, options: dict):
        head = self.task.header["object"]
        table = self.scene.create_actor_builder()
        table.add_box_collision(sapien.Pose([0, 0, -0.025]), half_size=[0.6, 0.6, 0.025])
        if self.scene.can_render():  # colours only with a renderer: a render material needs one
            table.add_box_visual(sapien.Pose([0, 0, -0.025]), half_size=[0.6, 0.6, 0.025],
                                 material=sapien.render.RenderMaterial(base_color=[0.55, 0.45, 0.35, 1.0]))
        table.initial_pose = sapien.Pose()
        self.table = table.build_static(name="table")
        material = sapien.physx.PhysxMaterial(float(head["static_friction"]), float(head["dynamic_friction"]),
                                              float(head["restitution"]))
        density = float(head["mass_kg"]) / max(float(head["volume_m3"]), 1e-9)
        builder = self.scene.create_actor_builder()
        for rel in head["collision"]:
            builder.add_convex_collision_from_file(str(self.task.path(rel)), material=material, density=density)
        if self.scene.can_render():
            builder.add_visual_from_file(str(self.task.path(head["visual"])),
                                         material=sapien.render.RenderMaterial(base_color=[0.9, 0.45, 0.1, 1.0]))
        if self.ref is None:
            self._load_task()
        builder.initial_pose = sapien.Pose(self.ref.numpy.object_pos[0], self.ref.object_quat[0].cpu().numpy())
        self.obj = builder.build(name="object")
        # A reconstructed object and a retargeted hand can start overlapping (a reset at a grasp frame): PhysX's
        # default depenetration speed then throws the hand metres away in one step.
        bodies = list(self.obj._bodies) + [b for link in self.agent.robot.links for b in link._bodies]
        for body in bodies:
            body.max_depenetration_velocity = self.cfg.max_depenetration_velocity
        self._map_joints()
        self._start = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)  # (N,) episode start frames
        self._prev_target: torch.Tensor | None = None  # (N,A) the previous control step's joint targets
        self._feedforward: torch.Tensor | None = None

    def _load_task(self) -> None:
        """What depends on the task alone, not on the scene: the reference, the object's surface samples and shape
        code. Made once; a reconfiguration (evaluate rebuilds the scene per rollout) keeps them."""
        self.ref = TaskReference(self.task, self.device)
        # The per-step arithmetic's arrays (egoaero.robot.terms): numpy for the single CPU env, torch on the GPU.
        self._ref = self.ref.torch if self.gpu_sim_enabled else self.ref.numpy
        mesh = trimesh.load(self.task.path(self.task.header["object"]["visual"]), force="mesh")
        self._surface = SurfaceSamples.from_mesh(mesh, 4000, np.random.default_rng(0))
        self._shape_code = self._native(self._basis_point_code().astype(np.float32))
        self._ahead = self._native(np.arange(1, self.cfg.future_frames + 1)[None])

    def _basis_point_code(self) -> np.ndarray:
        """(P,) distances from fixed basis points (a ball around the object's centre, object frame) to its surface."""
        rng = np.random.default_rng(0)
        d = rng.normal(size=(self.cfg.shape_points, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        pts = d * self.cfg.shape_radius * rng.uniform(0, 1, (self.cfg.shape_points, 1)) ** (1 / 3)
        pts += self._surface.points.mean(axis=0)
        return cKDTree(self._surface.points).query(pts)[0]

    def _map_joints(self) -> None:
        """Index maps between the task's driven joints, the articulation's qpos and the pd_joint_pos action."""
        names = list(self.task.header["robot"]["joint_names"])
        robot = self.agent.robot
        active = [j.name for j in robot.get_active_joints()]
        self._qpos_names = active
        tree = self.hand_spec.tree
        self._tree = tree
        action_names: list[str] = []
        for ctrl in self.agent.controller.controllers.values():
            if ctrl.action_space.shape[0]:
                action_names += [j.name for j in ctrl.joints]
        self._action_index = torch.as_tensor([names.index(n) for n in action_names], device=self.device)
        # (T,A) the reference's pd_joint_pos actions, gathered once: reference_action runs every replayed step
        self._reference_actions = self.ref.torch.robot_qpos[:, self._action_index].contiguous()
        self.action_joint_names: tuple[str, ...] = tuple(action_names)  # the pd_joint_pos action's components
        self._action_joints = [j for ctrl in self.agent.controller.controllers.values() if ctrl.action_space.shape[0]
                               for j in ctrl.joints]
        self._px_action_joints = [j._objs[0] for j in self._action_joints]  # CPU: the PhysX joints themselves
        links = robot.links_map
        self._tip_links = [links[n] for n in self.hand_spec.tip_links]
        self._keypoint_links = [links[n] for n in list(self.hand_spec.tip_links) + list(self.hand_spec.keypoint_links)]
        self._distal_links = [links[n] for n in self.hand_spec.distal_links]
        # CPU contact lookup (contact_forces): the physx components of the distal links and of the object
        self._distal_rows = {link._bodies[0]: i for i, link in enumerate(self._distal_links)}
        self._object_component = self.obj._bodies[0]
        # the finger of each keypoint row (tips, then the intermediate keypoints), from their MANO joints
        human = list(FINGERTIP_HUMAN) + list(self.hand_spec.keypoint_human)
        self._keypoint_finger = self._native(joint_fingers()[human])
        self._base_link = links[self.hand_spec.base_link]
        base_to_palm = np.linalg.inv(np.asarray(self.task.header["robot"]["palm_to_base"], float))
        self._base_to_palm = self._native(base_to_palm.astype(np.float32))

    def _native(self, x: np.ndarray) -> Any:
        """A numpy array as the per-step arithmetic takes it: as is on the CPU, a torch tensor on the GPU."""
        return torch.as_tensor(x, device=self.device) if self.gpu_sim_enabled else x

    def driven_to_qpos(self, q: np.ndarray) -> np.ndarray:
        """(N,Q) articulation qpos (mimic joints resolved) of driven configurations q (N,D) in the task's order."""
        values = self._tree.joint_values(q)
        return np.stack([values[n] for n in self._qpos_names], axis=1)

    def reference_action(self, frame: torch.Tensor) -> torch.Tensor:
        """(N,A) the pd_joint_pos action holding the retargeted joints of reference frames `frame` (N,)."""
        return self._reference_actions[torch.clamp(frame, 0, self.ref.T - 1)]

    # --- episodes ------------------------------------------------------------------------------------------------
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        b = len(env_idx)
        gen = self._episode_rng
        k = gen.randint(0, max(self.ref.T - 1, 1), b) if self.random_start else np.zeros(b, int)
        self._start[env_idx] = torch.as_tensor(k, dtype=torch.long, device=self.device)
        q0 = self.ref.numpy.robot_qpos[k]
        qpos = torch.as_tensor(self.driven_to_qpos(q0), dtype=torch.float32, device=self.device)
        self.agent.robot.set_qpos(qpos)
        self.agent.robot.set_qvel(torch.zeros_like(qpos))
        self.agent.controller.reset()
        if self.cfg.velocity_feedforward:
            start = self.reference_action(self._start[env_idx])
            if self._prev_target is None:
                self._prev_target = self.reference_action(self._start)
            self._prev_target[env_idx] = start
        noise = self.cfg.object_position_noise
        dxy = torch.as_tensor(gen.uniform(-noise, noise, (b, 2)), dtype=torch.float32, device=self.device)
        yaw = np.deg2rad(gen.uniform(-self.cfg.object_yaw_noise_deg, self.cfg.object_yaw_noise_deg, b))
        qz = torch.as_tensor(np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], 1), dtype=torch.float32,
                             device=self.device)
        kt = self._start[env_idx]
        p = self.ref.torch.object_pos[kt].clone()
        p[:, :2] += dxy
        q = _quat_mul(qz, self.ref.object_quat[kt])
        self.obj.set_pose(Pose.create_from_pq(p, q))
        self.obj.set_linear_velocity(torch.zeros((b, 3), device=self.device))
        self.obj.set_angular_velocity(torch.zeros((b, 3), device=self.device))
        self._set_friction(float(gen.uniform(*self.cfg.friction_range)))
        self._last_action = None

    def _set_friction(self, mu: float) -> None:
        for body in self.obj._bodies:
            for shape in body.get_collision_shapes():
                mat = shape.get_physical_material()
                mat.static_friction, mat.dynamic_friction = mu, 0.8 * mu

    def _step_action(self, action):
        if not isinstance(action, (torch.Tensor, np.ndarray)):
            return super()._step_action(action)
        a = torch.as_tensor(action, dtype=torch.float32, device=self.device).reshape(self.num_envs, -1)
        # Velocity feed-forward: the drives chase the targets' own rate of change. A position-only PD drive damps
        # against the motion and lags it by v * damping / stiffness (3 cm at 0.3 m/s for the hand's root).
        if self.gpu_sim_enabled:
            if self.cfg.velocity_feedforward:
                self._feedforward = (a - self._prev_target) * self._control_freq
                self._prev_target = a.clone()
            return super()._step_action(a)
        # CPU simulation: the targets go straight to the PhysX joints. ManiSkill's controller path turns every
        # joint's target into a tensor and back, one joint at a time, twice with the feed-forward (a third of a
        # step's time). pd_joint_pos here has no clipping, normalization or interpolation to skip. The arithmetic
        # is numpy's on views of the tensors: each torch op on a tiny CPU tensor costs 5-10 µs.
        target = a[0].numpy()
        for joint, x in zip(self._px_action_joints, target.tolist()):
            joint.set_drive_target(x)
        if self.cfg.velocity_feedforward:
            previous = self._prev_target[0].numpy()  # shares the tensor's memory: written back below
            velocity = (target - previous) * self._control_freq
            for joint, v in zip(self._px_action_joints, velocity.tolist()):
                joint.set_drive_velocity_target(v)
            previous[:] = target
        for _ in range(self._sim_steps_per_control):
            self.scene.step()
        self._after_control_step()
        return a

    def _before_control_step(self):
        if self.gpu_sim_enabled and self._feedforward is not None:
            self.agent.robot.set_joint_drive_velocity_targets(self._feedforward, self._action_joints)

    def set_residual(self, residual: torch.Tensor | None) -> None:
        """The residual action Delta a^R of the current step (for r_res); the residual policy sets it."""
        self._residual = residual

    # --- state ---------------------------------------------------------------------------------------------------
    # The readers below return the arithmetic's arrays: numpy for the single CPU env (the raw PhysX components'
    # values, 15x cheaper to read than ManiSkill's batched structs), torch batched on the GPU.
    @property
    def frame(self) -> torch.Tensor:
        """(N,) the reference frame the current state is compared with."""
        return _torch(clip(self._episode_index(), 0, self.ref.T - 1))

    def _episode_index(self) -> Any:
        """(N,) int frames since the reference's start: the episode's start frame plus the steps taken (unclamped)."""
        if self.gpu_sim_enabled:
            return self._start + self.elapsed_steps.long()
        return np.array([self._start[0].item() + self._elapsed_steps[0].item()])

    def _positions(self, links) -> Any:
        """(N,L,3) link origins, table frame."""
        if self.gpu_sim_enabled:
            return torch.stack([link.pose.p for link in links], dim=1)
        return np.array([[o.entity_pose.p for o in link._objs] for link in links], np.float32).transpose(1, 0, 2)

    def _matrix(self, entity) -> Any:
        """(N,4,4) pose of a ManiSkill actor or link, table frame."""
        if self.gpu_sim_enabled:
            return entity.pose.to_transformation_matrix()
        # actors hold sapien Entities (.pose), links physx link components (.entity_pose)
        return np.array([(o.pose if isinstance(o, sapien.Entity) else o.entity_pose).to_transformation_matrix()
                         for o in entity._objs], np.float32)

    def _object_velocity(self) -> Any:
        """(N,6) the object's linear (m/s) then angular (rad/s) velocity."""
        if self.gpu_sim_enabled:
            return torch.cat([self.obj.linear_velocity, self.obj.angular_velocity], dim=-1)
        body = self.obj._bodies[0]
        return np.concatenate([body.linear_velocity, body.angular_velocity])[None].astype(np.float32)

    def _palm_velocity(self) -> Any:
        """(N,3) linear velocity of the robot's base link, m/s."""
        if self.gpu_sim_enabled:
            return self._base_link.linear_velocity
        return np.asarray(self._base_link._objs[0].linear_velocity, np.float32)[None]

    def _joint_power(self) -> Any:
        """(N,) sum over the joints of |joint force x joint velocity|, W."""
        if self.gpu_sim_enabled:
            robot = self.agent.robot
            return (robot.get_qf() * robot.get_qvel()).abs().sum(-1)
        px = self.agent.robot._objs[0]
        return np.abs(px.qf * px.qvel).sum(-1, keepdims=True).astype(np.float32)

    def _as_arithmetic(self, x: torch.Tensor) -> Any:
        """A torch tensor (an action) as the arithmetic's array."""
        return x if self.gpu_sim_enabled else x.detach().cpu().numpy().astype(np.float32)

    def robot_keypoints(self) -> torch.Tensor:
        """(N,K,3) robot tips then intermediate keypoints, rows matching the human keypoints, table frame."""
        return _torch(self._positions(self._keypoint_links))

    def robot_palm(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(N,3), (N,3,3) the robot's palm frame (its base link through the task's fixed offset)."""
        palm = _torch(self._palm_matrix())
        return palm[:, :3, 3], palm[:, :3, :3]

    def _palm_matrix(self) -> Any:
        return self._matrix(self._base_link) @ self._base_to_palm

    def keypoint_distances(self, keypoints: Any, object_matrix: Any) -> Any:
        """(N,K) signed distances of robot keypoints (N,K,3) to the object surface, metres, > 0 outside, +inf beyond
        the nearness radius (the nearest sample's normal decides the sign, trustworthy only near the surface);
        object_matrix (N,4,4) the object's pose."""
        as_np = [x.cpu().numpy() if isinstance(x, torch.Tensor) else x for x in (keypoints, object_matrix)]
        sd, _ = batched_signed_distances(as_np[0].astype(float), as_np[1].astype(float), self._surface, _NEAR,
                                         workers=1)
        return self._native(sd.astype(np.float32))

    def contact_forces(self) -> Any:
        """(N,5) contact force magnitude, newtons, between each fingertip's distal link and the object."""
        if self.gpu_sim_enabled:
            return torch.stack([torch.linalg.norm(self.scene.get_pairwise_contact_forces(link, self.obj), dim=-1)
                                for link in self._distal_links], dim=1)
        # CPU simulation: one pass over the step's contacts for all five links (ManiSkill's pairwise query walks
        # the whole contact list once per pair). The bodies are compared as PhysX components, which the contacts
        # hold: going through their entities cost 10x the loop (a 16-part object on a table has 16 contacts).
        obj, row = self._object_component, self._distal_rows
        hits = []  # (link row, sign, impulse) of every contact point between a distal link and the object
        for contact in self.scene.px.get_contacts():
            a, b = contact.bodies
            i, sign = (row.get(a), 1.0) if b is obj else ((row.get(b), -1.0) if a is obj else (None, 0.0))
            if i is not None:
                hits += [(i, sign, p.impulse) for p in contact.points]
        impulse = np.zeros((5, 3))
        if hits:  # one scatter-add: numpy calls per contact cost more than the contact loop itself
            rows, signs, values = zip(*hits)
            np.add.at(impulse, list(rows), np.asarray(values, float) * np.asarray(signs)[:, None])
        force = np.linalg.norm(impulse, axis=1) / self.scene.px.timestep
        return force[None].astype(np.float32)

    def evaluate(self) -> dict[str, Any]:
        """Per-frame errors and the fail/success flags; also the step's measurements (keypoints, palm frame, and in
        stage II the keypoint-surface distances and fingertip forces), kept for the observation and the reward
        of the same step (ManiSkill's step evaluates first). Values are torch tensors."""
        step = self._episode_index()
        palm = self._palm_matrix()
        m = Measured(clip(step, 0, self.ref.T - 1), self._matrix(self.obj), self._positions(self._keypoint_links),
                     palm[:, :3, 3], palm[:, :3, :3])
        pos_err, rot_err, tip_err = tracking_errors(self._ref, m)
        out = {"object_position_error": pos_err, "object_rotation_error": rot_err, "fingertip_error": tip_err,
               "frame": m.frame, "keypoints": m.keypoints, "object_matrix": m.object_matrix,
               "palm_position": m.palm_position, "palm_rotation": m.palm_rotation}
        # a simulation that blew up (non-finite or metres-away keypoints) fails whatever the thresholds say
        fail = ~(tip_err <= self.cfg.max_hand_error)
        if self.stage == "residual":
            # Stage I tracks the hand alone (the paper's pi_I has no object state); stage II answers for the object
            # and for fingers that go through it, and measures what its observation and reward need.
            m.keypoint_distance = self.keypoint_distances(m.keypoints, m.object_matrix)
            m.fingertip_force = self.contact_forces()
            m.object_velocity = self._object_velocity()
            penetration = non_contact_penetration(self._ref, m, self._keypoint_finger)
            fail = fail | ((pos_err > self.cfg.max_object_position_error)
                           | (rot_err > np.deg2rad(self.cfg.max_object_rotation_error_deg))
                           | (penetration > self.cfg.max_penetration))
            out.update(penetration=penetration, keypoint_distance=m.keypoint_distance,
                       fingertip_force=m.fingertip_force)
        if not self.early_termination:
            fail = fail & False
        out.update(success=(step >= self.ref.T - 1) & ~fail, fail=fail)
        self._measured = m
        return {k: _torch(v) for k, v in out.items()}

    # --- observations --------------------------------------------------------------------------------------------
    def _get_obs_extra(self, info: dict):
        state = None
        if self.stage == "residual":
            state = {"object_velocity": self._measured.object_velocity, "shape_code": self._shape_code}
        obs = observation_extra(self._ref, self._measured, self._ahead, state, _NEAR)
        if self._flat_on_cpu:
            return obs  # numpy until _flatten_raw_obs makes the one flat tensor
        return {k: _torch(v) for k, v in obs.items()}

    @property
    def _flat_on_cpu(self) -> bool:
        return not self.gpu_sim_enabled and self._obs_mode == "state"

    def _flatten_raw_obs(self, obs: Any):
        if not self._flat_on_cpu:
            return super()._flatten_raw_obs(obs)
        # The vector ManiSkill's flatten_state_dict makes (every leaf (N,-1), in insertion order: agent, extra) in
        # one numpy concatenate and one hand-off to torch; it made a tensor per leaf and hstacked them (50 µs of a
        # stage II step).
        leaves: list[np.ndarray] = []

        def walk(node: dict) -> None:
            for v in node.values():
                if isinstance(v, dict):
                    walk(v)
                else:
                    leaves.append((v.numpy() if isinstance(v, torch.Tensor) else v).reshape(self.num_envs, -1))

        walk(obs)
        return torch.from_numpy(np.concatenate(leaves, axis=1, dtype=np.float32))

    # --- reward --------------------------------------------------------------------------------------------------
    def reward_terms(self, action: torch.Tensor, info: dict) -> dict[str, torch.Tensor]:
        """The paper's reward terms (egoaero.robot.terms.reward_terms) for the current state (each (N,)); the
        previous action becomes `action`."""
        a = self._as_arithmetic(action)
        last = self._last_action if self._last_action is not None else a
        residual = None if self._residual is None else self._as_arithmetic(self._residual)
        obj_v = self._measured.object_velocity[:, :3] if self.stage == "residual" else None
        terms = reward_terms(self.cfg.rewards, self._ref, self._measured, a, last, self._palm_velocity(),
                             self._joint_power(), obj_v, residual)
        self._last_action = a.copy() if isinstance(a, np.ndarray) else a.clone()
        return {k: _torch(v) for k, v in terms.items()}

    def compute_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        terms = self.reward_terms(action, info)
        info["reward_terms"] = terms
        return terms["total"]

    def compute_normalized_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        return self.compute_dense_reward(obs, action, info)  # already in [0, 1]


def _quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product of (N,4) wxyz quaternions."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                        aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], dim=-1)


def make_env(task_dir: str, config: EnvConfig, stage: str = "tracking", **kwargs):
    """The gymnasium env for a task directory (render_backend "none" unless given)."""
    import gymnasium as gym

    kwargs.setdefault("render_backend", "none")
    kwargs.setdefault("obs_mode", "state")
    kwargs.setdefault("control_mode", "pd_joint_pos")
    return gym.make(ENV_ID, task_dir=str(task_dir), stage=stage, config=replace(config), **kwargs)
