"""Reconstructed-mesh metrics: accuracy, completion, Chamfer distance, F-score.

Both meshes are in the same frame (the object frame), metres. Each mesh is
sampled uniformly by area; distances go from those samples to the other
mesh's surface (exact point-to-triangle distance, see
:class:`egoaero.geometry.surface.MeshProximity`), so two identical meshes score
exactly zero and the scores do not depend on a sample-spacing bias.
"""

from __future__ import annotations

import numpy as np
import trimesh

from egoaero.geometry.surface import MeshProximity, SurfaceSamples

# Candidate triangles per query per search tree in MeshProximity; 8 finds the
# true nearest triangle for every query near the surface in practice.
_CANDIDATES = 8


def surface_distances(
    source: trimesh.Trimesh,
    target: trimesh.Trimesh,
    *,
    n_samples: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """Distances from area-uniform samples of ``source`` to the surface of ``target``.

    Args:
        source: mesh whose surface is sampled, metres.
        target: mesh measured against, same frame, metres.
        n_samples: samples on ``source`` (also the dense candidate samples on ``target``).
        rng: numpy generator for both sample sets.

    Returns:
        (n_samples,) unsigned distances, metres.
    """
    samples = SurfaceSamples.from_mesh(source, n_samples, rng)
    proximity = MeshProximity.from_mesh(target, n_samples, rng, k=_CANDIDATES)
    _, distance, _ = proximity.closest(samples.points)
    return distance


def fscore(
    accuracy_distances: np.ndarray, completion_distances: np.ndarray, *, threshold: float
) -> float:
    """F-score at a distance threshold (Tanks and Temples definition).

    precision = fraction of reconstruction samples closer than ``threshold`` to
    the truth; recall = fraction of truth samples closer than ``threshold`` to
    the reconstruction; F = 2 P R / (P + R), 0 when both are 0.

    Args:
        accuracy_distances: (N,) reconstruction-to-truth distances, metres.
        completion_distances: (M,) truth-to-reconstruction distances, metres.
        threshold: metres.

    Returns:
        F-score in [0, 1].
    """
    if not threshold > 0.0:
        raise ValueError(f"threshold must be positive, got {threshold}")
    precision = float(np.mean(np.asarray(accuracy_distances) < threshold))
    recall = float(np.mean(np.asarray(completion_distances) < threshold))
    if precision + recall == 0.0:
        return 0.0
    return 2.0 * precision * recall / (precision + recall)


def mesh_metrics(
    reconstruction: trimesh.Trimesh,
    truth: trimesh.Trimesh,
    *,
    n_samples: int,
    seed: int,
    fscore_threshold: float,
) -> dict[str, float]:
    """The contract's mesh block.

    accuracy_mm: mean distance, reconstruction samples -> truth surface.
    completion_mm: mean distance, truth samples -> reconstruction surface.
    chamfer_mm: (accuracy_mm + completion_mm) / 2.
    fscore_5mm: F-score at ``fscore_threshold`` (the key is named for the
    project's 5 mm setting).

    Args:
        reconstruction: reconstructed mesh, object frame, metres.
        truth: ground-truth mesh, same frame, metres.
        n_samples: surface samples per mesh (e.g. 10000).
        seed: seed of the sampling; the same seed gives the same numbers.
        fscore_threshold: metres.

    Returns:
        chamfer_mm, accuracy_mm, completion_mm, fscore_5mm.
    """
    if n_samples <= 0:
        raise ValueError(f"n_samples must be positive, got {n_samples}")
    rng_acc, rng_comp = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    acc = surface_distances(reconstruction, truth, n_samples=n_samples, rng=rng_acc)
    comp = surface_distances(truth, reconstruction, n_samples=n_samples, rng=rng_comp)
    accuracy_mm = 1000.0 * float(acc.mean())
    completion_mm = 1000.0 * float(comp.mean())
    return {
        "chamfer_mm": 0.5 * (accuracy_mm + completion_mm),
        "accuracy_mm": accuracy_mm,
        "completion_mm": completion_mm,
        "fscore_5mm": fscore(acc, comp, threshold=fscore_threshold),
    }
