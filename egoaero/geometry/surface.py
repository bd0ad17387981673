"""Surface samples of a triangle mesh and distances to it.

All arrays are in the mesh's own frame (the object frame for object meshes),
metres. Normals are the mesh's face normals, outward for a consistently wound
watertight mesh, which is what makes the signed distance positive outside.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import trimesh
from scipy.spatial import cKDTree


class SignedDistance(NamedTuple):
    """Result of :meth:`SurfaceSamples.signed_distance` for M query points."""

    distance: np.ndarray  # (M,) metres; > 0 outside (along the normal), < 0 inside
    index: np.ndarray  # (M,) int, index of the nearest surface sample
    normal: np.ndarray  # (M, 3) unit normal of the nearest sample


@dataclass(frozen=True, eq=False)
class SurfaceSamples:
    """Area-weighted random points on a mesh surface with their normals and a k-d tree.

    Attributes:
        points: (N, 3) surface points, metres, mesh frame.
        normals: (N, 3) unit outward normals of the faces the points lie on.
        face_index: (N,) int, face of each point.
        tree: k-d tree over ``points``.
    """

    points: np.ndarray
    normals: np.ndarray
    face_index: np.ndarray
    tree: cKDTree

    @classmethod
    def from_mesh(
        cls, mesh: trimesh.Trimesh, count: int, rng: np.random.Generator
    ) -> SurfaceSamples:
        """Sample ``count`` points uniformly by area.

        Args:
            mesh: triangle mesh, metres.
            count: number of samples N (> 0).
            rng: numpy generator; the same generator state gives the same samples.
        """
        if count <= 0:
            raise ValueError(f"sample count must be positive, got {count}")
        if len(mesh.faces) == 0:
            raise ValueError("cannot sample a mesh without faces")
        points, face_index = trimesh.sample.sample_surface(mesh, int(count), seed=rng)
        points = np.asarray(points, dtype=float)
        face_index = np.asarray(face_index, dtype=np.int64)
        normals = np.asarray(mesh.face_normals, dtype=float)[face_index]
        return cls(points=points, normals=normals, face_index=face_index, tree=cKDTree(points))

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @cached_property
    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(3,) centre (the samples' mean) and radius, metres, of a ball holding every sample."""
        centre = self.points.mean(axis=0)
        return centre, float(np.linalg.norm(self.points - centre, axis=1).max())

    def nearest(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest surface sample of each query point.

        Args:
            x: (M, 3) query points, metres, mesh frame.

        Returns:
            distance: (M,) Euclidean distance to the nearest sample, metres.
            index: (M,) int index of that sample.
        """
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        distance, index = self.tree.query(x)
        return np.asarray(distance, dtype=float), np.asarray(index, dtype=np.int64)

    def signed_distance(self, x: np.ndarray) -> SignedDistance:
        """The paper's ``s_t(x) = (x - pi(x))^T n_pi(x)`` with pi(x) the nearest sample.

        Args:
            x: (M, 3) query points, metres, mesh frame.

        Returns:
            :class:`SignedDistance` (distance (M,) metres, index (M,), normal (M, 3)).
        """
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        _, index = self.nearest(x)
        n = self.normals[index]
        distance = np.einsum("ij,ij->i", x - self.points[index], n)
        return SignedDistance(distance=distance, index=index, normal=n)


@dataclass(frozen=True, eq=False)
class MeshProximity:
    """Closest points on a triangle mesh, for many queries against one mesh.

    Each query is tested exactly against a few candidate triangles: those that
    hold its ``k`` nearest dense surface samples and its ``k`` nearest face
    centroids (the centroids make sure even tiny faces are candidates). The
    result is the exact point-to-mesh distance whenever the nearest triangle is
    among the candidates, which is the case unless the query is far from the
    surface compared with the sample spacing; otherwise it is an upper bound.
    An exhaustive search (as ``trimesh.proximity``) is several seconds for
    10k far queries on a 80k-face mesh; this is a fraction of a second.

    Attributes:
        triangles: (F, 3, 3) triangle vertices, metres, mesh frame.
        samples: surface samples of the mesh.
        centroid_tree: k-d tree over the F face centroids.
        k: candidates taken from each tree per query.
    """

    triangles: np.ndarray
    samples: SurfaceSamples
    centroid_tree: cKDTree
    k: int

    @classmethod
    def from_mesh(
        cls, mesh: trimesh.Trimesh, sample_count: int, rng: np.random.Generator, k: int
    ) -> MeshProximity:
        """Build the search structures.

        Args:
            mesh: triangle mesh, metres.
            sample_count: dense surface samples used to find candidate faces.
            rng: numpy generator for the samples.
            k: candidate count per tree per query (>= 1).
        """
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        triangles = np.asarray(mesh.triangles, dtype=float)
        samples = SurfaceSamples.from_mesh(mesh, sample_count, rng)
        return cls(
            triangles=triangles,
            samples=samples,
            centroid_tree=cKDTree(triangles.mean(axis=1)),
            k=int(k),
        )

    def closest(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest surface point of each query.

        Args:
            x: (M, 3) query points, metres, mesh frame.

        Returns:
            points: (M, 3) closest points on the mesh, metres.
            distance: (M,) unsigned distances, metres.
            face: (M,) int face index of the closest point.
        """
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        m = x.shape[0]
        if m == 0:
            return np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.int64)
        k_s = min(self.k, len(self.samples))
        k_c = min(self.k, self.triangles.shape[0])
        _, idx_s = self.samples.tree.query(x, k=k_s)
        _, idx_c = self.centroid_tree.query(x, k=k_c)
        faces = np.concatenate(
            [
                self.samples.face_index[np.asarray(idx_s).reshape(m, k_s)],
                np.asarray(idx_c, dtype=np.int64).reshape(m, k_c),
            ],
            axis=1,
        )
        n_cand = faces.shape[1]
        cand_points = trimesh.triangles.closest_point(
            self.triangles[faces.reshape(-1)], np.repeat(x, n_cand, axis=0)
        ).reshape(m, n_cand, 3)
        d2 = np.sum((cand_points - x[:, None, :]) ** 2, axis=-1)
        best = np.argmin(d2, axis=1)
        rows = np.arange(m)
        return cand_points[rows, best], np.sqrt(d2[rows, best]), faces[rows, best]
