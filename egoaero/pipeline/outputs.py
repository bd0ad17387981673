"""File names that stages write and `egoaero eval` reads (relative to the run directory). One place, so a stage
and the scorer can never disagree about where an output lives."""

from __future__ import annotations

# track_object: (T,4,4) object(canonical)-to-camera poses, metres; status (T,) int; valid (T,) bool
OBJECT_POSES = "track_object/object_poses.npy"
OBJECT_VALID = "track_object/valid.npy"
# reconstruct_object: final mesh in the canonical object frame, metres
OBJECT_MESH = "reconstruct_object/object.obj"
# hand: joints (T,21,3) camera frame, metres, before and after the depth correction; valid (T,) bool
HAND_JOINTS_BEFORE = "hand/joints_before.npy"
HAND_JOINTS_AFTER = "hand/joints.npy"
HAND_VALID = "hand/valid.npy"
# ego_motion: (T,4,4) camera-to-world poses, metres
CAMERA_POSES = "ego_motion/camera_poses.npy"
# contact_opt: per-frame gaps and corrections (npz, see egoaero.metrics.contact_metrics for the arrays)
CONTACT_REPORT = "contact_opt/contact_report.npz"
# quality: the decision report (JSON)
QUALITY_REPORT = "quality/quality.json"
# retarget: robot vs human tips/keypoints (npz)
RETARGET_REPORT = "retarget/retarget_report.npz"
# evaluate: the policy block (JSON)
POLICY_METRICS = "evaluate/policy_metrics.json"
# score: the metrics contract JSON
METRICS = "metrics.json"
