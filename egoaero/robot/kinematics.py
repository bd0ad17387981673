"""Batched forward kinematics of a URDF tree with mimic joints, in numpy.

The URDF is parsed with the parser pytorch_kinematics ships (a mani-skill dependency). The forward pass is written
here because retargeting evaluates it for every frame of a sequence at once, several times per solver iteration,
and it must follow mimic joints (q = multiplier * q_leader + offset), also through chains of mimics (the Inspire
thumb IP mimics the thumb MCP, itself a mimic of CMC pitch: the case dex-retargeting's adaptor cannot take).
pytorch_kinematics has no mimic joints and its torch pass took 12 ms for 300 configurations where this takes 5 ms;
the two agree within 2e-7 m (tested). `point_jacobian` gives the solver analytic position Jacobians (one pass
instead of a forward-difference pass per column: retargeting 2.3x faster at the same solution).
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


def _skew(v: np.ndarray) -> np.ndarray:
    """(3,3) the cross-product matrix [v]_x."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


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
        # _downstream[i, l]: link l is joint i's child or below it (joint i moves it)
        self._downstream = np.zeros((len(self._joints), len(self.links)), bool)
        by_child = {j.child: i for i, j in enumerate(self._joints)}
        for i in reversed(range(len(self._joints))):  # stored parents first: a joint is complete before its parent
            j = self._joints[i]
            self._downstream[i, j.child] = True
            if j.parent in by_child:
                self._downstream[by_child[j.parent]] |= self._downstream[i]
        self._skew = [(_skew(j.axis), _skew(j.axis) @ _skew(j.axis)) for j in self._joints]
        self._movable = [i for i, j in enumerate(self._joints) if j.kind != "fixed"]
        movable = [self._joints[i] for i in self._movable]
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
            m = poses[:, j.parent] @ j.origin
            if j.kind in ("revolute", "continuous"):
                # Rodrigues on the fixed axis, R (I + sin a K + (1 - cos a) K^2), as products with constants
                a = values[:, i, None, None]
                k, k2 = self._skew[i]
                r = m[:, :3, :3]
                m[:, :3, :3] = r + np.sin(a) * (r @ k) + (1.0 - np.cos(a)) * (r @ k2)
            elif j.kind == "prismatic":
                m[:, :3, 3] += (m[:, :3, :3] @ j.axis) * values[:, i, None]
            poses[:, j.child] = m
        if links is None:
            return poses
        return poses[:, [self.link_index(n) for n in links]]

    def point_jacobian(self, q: np.ndarray, links: list[str], points: np.ndarray | None = None,
                       rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Positions and their Jacobian with respect to the driven joints, in the root link's frame.

        Point p is points[p] (metres, in its link's frame) on link links[rows[p]]; by default the links' origins, one
        per link. Returns x (N,P,3) and J (N,P,3,D) for configurations q (N,D): a revolute joint i upstream of a
        point moves it by a_i x (x - o_i) per radian (world axis a_i through the joint origin o_i), a prismatic one
        by a_i per metre, each scaled by the joint's dependence on the driven joint (mimics included). Analytic:
        one forward pass instead of D + 1 for forward differences.
        """
        q = np.atleast_2d(np.asarray(q, float))
        idx = np.array([self.link_index(n) for n in links])
        if points is None:
            points, rows = np.zeros((len(links), 3)), np.arange(len(links))
        link_of = idx[np.asarray(rows)]  # (P,) link index of each point
        poses = self.forward(q)
        lp = poses[:, link_of]
        x = np.einsum("npij,pj->npi", lp[..., :3, :3], points) + lp[..., :3, 3]
        Jm = np.zeros((len(self._movable),) + x.shape)  # per movable joint, then mapped to the driven ones at once
        for m, i in enumerate(self._movable):
            j = self._joints[i]
            on = self._downstream[i][link_of]
            if not on.any():
                continue
            child = poses[:, j.child]
            a = child[:, :3, :3] @ j.axis  # (N,3) the joint axis, root frame (the motion leaves it fixed)
            if j.kind == "prismatic":
                Jm[m][:, on] = a[:, None]
                continue
            d = x[:, on] - child[:, None, :3, 3]
            ax, ay, az = a[:, None, 0], a[:, None, 1], a[:, None, 2]
            Jm[m][:, on] = np.stack([ay * d[..., 2] - az * d[..., 1], az * d[..., 0] - ax * d[..., 2],
                                     ax * d[..., 1] - ay * d[..., 0]], axis=-1)
        J = np.tensordot(Jm, self._A[self._movable], axes=([0], [0]))  # (N,P,3,D)
        return x, J

    def link_index(self, name: str) -> int:
        try:
            return self.links.index(name)
        except ValueError:
            raise KeyError(f"the URDF has no link '{name}'") from None

    def clip(self, q: np.ndarray) -> np.ndarray:
        """q (N,D) clipped to the driven joints' limits."""
        return np.clip(q, self.lower, self.upper)
