"""Every number of the metrics contract (see DESIGN.md), one module per block.

Each block has plain functions and one ``<block>_metrics(...)`` returning
exactly that block's contract keys. Undefined values (a mean over no frame,
errors of zero successful rollouts) are None, i.e. JSON null.
"""

from egoaero.metrics.camera import camera_metrics
from egoaero.metrics.contact import contact_metrics
from egoaero.metrics.hand import hand_metrics
from egoaero.metrics.mesh import mesh_metrics
from egoaero.metrics.object import object_metrics
from egoaero.metrics.policy import RolloutErrors, SuccessThresholds, policy_metrics, rollout_errors
from egoaero.metrics.quality import quality_metrics
from egoaero.metrics.retarget import retarget_metrics

__all__ = [
    "RolloutErrors",
    "SuccessThresholds",
    "camera_metrics",
    "contact_metrics",
    "hand_metrics",
    "mesh_metrics",
    "object_metrics",
    "policy_metrics",
    "quality_metrics",
    "retarget_metrics",
    "rollout_errors",
]
