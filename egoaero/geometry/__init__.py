"""Geometry core: SO(3)/SE(3), robust kernels, alignment, camera model, mesh surfaces.

Conventions: metres and radians; poses are (..., 4, 4) homogeneous matrices
mapping a source frame into a target frame; twists are ordered (rho, phi);
the camera frame is OpenCV's (x right, y down, z forward).
"""

from egoaero.geometry import align, camera, robust, se3, so3, surface
from egoaero.geometry.align import kabsch, umeyama
from egoaero.geometry.robust import RobustKernel
from egoaero.geometry.surface import MeshProximity, SignedDistance, SurfaceSamples

__all__ = [
    "MeshProximity",
    "RobustKernel",
    "SignedDistance",
    "SurfaceSamples",
    "align",
    "camera",
    "kabsch",
    "robust",
    "se3",
    "so3",
    "surface",
    "umeyama",
]
