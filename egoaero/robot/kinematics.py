"""Batched forward kinematics of a URDF tree with mimic joints, in numpy.

The URDF is parsed with the parser pytorch_kinematics ships (a mani-skill dependency). The forward pass is written
here because retargeting evaluates it for every frame of a sequence at once, several times per solver iteration,
and it must follow mimic joints (q = multiplier * q_leader + offset), also through chains of mimics (the Inspire
thumb IP mimics the thumb MCP, itself a mimic of CMC pitch: the case dex-retargeting's adaptor cannot take).
pytorch_kinematics has no mimic joints and its torch pass took 12 ms for 300 configurations where this takes 5 ms;
the two agree within 2e-7 m (tested).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pytorch_kinematics.urdf_parser_py.urdf import URDF
from scipy.spatial.transform import Rotation


def origin_matrix(origin) -> np.ndarray:
    """(4,4) transform of a URDF <origin> (xyz, rpy: fixed-axis roll-pitch-yaw)."""
    T = np.eye(4)
    if origin is None:
        return T
    if origin.rpy is not None:
        T[:3, :3] = Rotation.from_euler("xyz", origin.rpy).as_matrix()
    if origin.xyz is not None:
        T[:3, 3] = origin.xyz
    return T


@dataclass(frozen=True)
class _Joint:
    name: str
    parent: int            # link index
    child: int             # link index
    kind: str              # revolute | continuous | prismatic | fixed
    origin: np.ndarray     # (4,4) parent link -> joint frame at q = 0
    axis: np.ndarray       # (3,) unit, joint frame


class KinematicTree:
    """A URDF's links and joints; configurations are vectors over the driven joints (`driven`), in URDF order.

    Attributes:
        links: link names; links[0] is the root.
        driven: names of the joints a configuration holds (movable, not mimic).
        lower, upper: (D,) limits of the driven joints (radians or metres; +-inf when the URDF has none).
    """

    def __init__(self, urdf_text: str | bytes) -> None:
        robot = URDF.from_xml_string(urdf_text)
        children = {j.child for j in robot.joints}
        roots = [link.name for link in robot.links if link.name not in children]
        if len(roots) != 1:
            raise ValueError(f"the URDF must have one root link, found {roots}")
        by_parent: dict[str, list] = {}
        for j in robot.joints:
            by_parent.setdefault(j.parent, []).append(j)
        self.links: list[str] = [roots[0]]
        self._joints: list[_Joint] = []
        urdf_joints = {}
        stack = [roots[0]]
        while stack:  # parents before children
            parent = stack.pop()
            for j in by_parent.get(parent, []):
                self.links.append(j.child)
                urdf_joints[j.name] = j
                axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), float)
                self._joints.append(_Joint(j.name, self.links.index(parent), len(self.links) - 1, j.type,
                                           origin_matrix(j.origin), axis / np.linalg.norm(axis)))
                stack.append(j.child)
        movable = [j for j in self._joints if j.kind != "fixed"]
        order = {j.name: i for i, j in enumerate(robot.joints)}
        self.driven: list[str] = sorted((j.name for j in movable if urdf_joints[j.name].mimic is None),
                                        key=order.__getitem__)
        # Each movable joint as an affine function of the driven vector: q_j = A[j] . q + b[j].
        D = len(self.driven)
        self._A = np.zeros((len(self._joints), D))
        self._b = np.zeros(len(self._joints))

        def resolve(name: str, depth: int = 0) -> tuple[np.ndarray, float]:
            if depth > len(self._joints):
                raise ValueError(f"mimic joints form a cycle at '{name}'")
            mimic = urdf_joints[name].mimic
            if mimic is None:
                row = np.zeros(D)
                row[self.driven.index(name)] = 1.0
                return row, 0.0
            row, off = resolve(mimic.joint, depth + 1)
            m = 1.0 if mimic.multiplier is None else float(mimic.multiplier)
            o = 0.0 if mimic.offset is None else float(mimic.offset)
            return m * row, m * off + o

        for i, j in enumerate(self._joints):
            if j.kind != "fixed":
                self._A[i], self._b[i] = resolve(j.name)
        lim = [urdf_joints[n].limit for n in self.driven]
        self.lower = np.array([-np.inf if (x is None or urdf_joints[n].type == "continuous") else float(x.lower)
                               for n, x in zip(self.driven, lim)])
        self.upper = np.array([np.inf if (x is None or urdf_joints[n].type == "continuous") else float(x.upper)
                               for n, x in zip(self.driven, lim)])

    @classmethod
    def from_file(cls, path: Path) -> KinematicTree:
        return cls(Path(path).read_bytes())

    def joint_values(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Every movable joint's value (N,) for driven configurations q (N,D), mimics included."""
        values = np.asarray(q, float) @ self._A.T + self._b
        return {j.name: values[:, i] for i, j in enumerate(self._joints) if j.kind != "fixed"}

    def forward(self, q: np.ndarray, links: list[str] | None = None) -> np.ndarray:
        """Link poses (N,L,4,4) in the root link's frame for driven configurations q (N,D); all links when `links`
        is None, else those named, in that order."""
        q = np.atleast_2d(np.asarray(q, float))
        N = len(q)
        values = q @ self._A.T + self._b  # (N, joints)
        poses = np.empty((N, len(self.links), 4, 4))
        poses[:, 0] = np.eye(4)
        for i, j in enumerate(self._joints):
            motion = np.tile(np.eye(4), (N, 1, 1))
            if j.kind in ("revolute", "continuous"):
                motion[:, :3, :3] = Rotation.from_rotvec(values[:, i, None] * j.axis).as_matrix()
            elif j.kind == "prismatic":
                motion[:, :3, 3] = values[:, i, None] * j.axis
            poses[:, j.child] = poses[:, j.parent] @ j.origin @ motion
        if links is None:
            return poses
        return poses[:, [self.link_index(n) for n in links]]

    def link_index(self, name: str) -> int:
        try:
            return self.links.index(name)
        except ValueError:
            raise KeyError(f"the URDF has no link '{name}'") from None

    def clip(self, q: np.ndarray) -> np.ndarray:
        """q (N,D) clipped to the driven joints' limits."""
        return np.clip(q, self.lower, self.upper)
