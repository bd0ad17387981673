"""File names that stages write and `egoaero eval` reads (relative to the run directory). One place, so a stage
and the scorer can never disagree about where an output lives."""

from __future__ import annotations

# track_object: (T,4,4) object(canonical)-to-camera poses, metres, NaN where no pose; valid (T,) bool (has a pose);
# status (T,) int8 egoaero.object.result.TrackStatus (observed / interpolated / lost / rejected)
OBJECT_POSES = "track_object/object_poses.npy"
OBJECT_VALID = "track_object/valid.npy"
OBJECT_STATUS = "track_object/status.npy"
# track_object per-frame diagnostics (npz): residual_mm, inlier_ratio, confidence (T,) float; matches (T,) int;
# reason (T,) int8 index into egoaero.object.result.REASONS (-1: the frame has a pose)
OBJECT_TRACK_REPORT = "track_object/track_report.npz"
# track_object memory pool (npz): frames (P,) int, poses (P,4,4) object-to-camera, quality (P,)
OBJECT_KEYFRAMES = "track_object/keyframes.npz"
# track_object fused object: the TSDF field (npz, egoaero.object.tsdf.TSDFVolume.to_arrays) and its surface
# cloud (npz: points (N,3), normals (N,3), canonical object frame, metres) for the reconstruction stage
OBJECT_FIELD = "track_object/field.npz"
OBJECT_CLOUD = "track_object/object_cloud.npz"
# reconstruct_object: final mesh M_O and coarse mesh M_coarse in the canonical object frame, metres; convex parts
# for simulation (part_000.obj ...) with the coacd parameters (params.json); per-mesh stats (JSON)
OBJECT_MESH = "reconstruct_object/object.obj"
OBJECT_COARSE_MESH = "reconstruct_object/object_coarse.obj"
OBJECT_COLLISION_DIR = "reconstruct_object/collision"
OBJECT_MESH_STATS = "reconstruct_object/mesh_stats.json"
# hand: joints (T,21,3) camera frame, metres, before and after the depth correction; valid (T,) bool
HAND_JOINTS_BEFORE = "hand/joints_before.npy"
HAND_JOINTS_AFTER = "hand/joints.npy"
HAND_VALID = "hand/valid.npy"
# ego_motion: (T,4,4) camera-to-world poses, metres
CAMERA_POSES = "ego_motion/camera_poses.npy"
# contact_opt: per-frame gaps and corrections (npz; what egoaero.metrics.contact_metrics reads). Fingers are
# thumb, index, middle, ring, little; gaps are signed distances to the object surface (> 0 floating, < 0
# penetrating), NaN where there is no hand:
#   gaps_before (T,5), gaps_after (T,5) float, metres; grasp (T,) bool, the grasp (active manipulation) frames;
#   opposing_finger (T,) int, 1..4 on grasp frames; penetration_after (T,) or (T,V) float >= 0, metres;
#   wrist_before (T,3), wrist_after (T,3) float, metres, one common frame (table)
CONTACT_REPORT = "contact_opt/contact_report.npz"
CONTACT_REPORT_KEYS = ("gaps_before", "gaps_after", "grasp", "opposing_finger", "penetration_after",
                       "wrist_before", "wrist_after")
# quality: the decision report (JSON)
QUALITY_REPORT = "quality/quality.json"
# retarget: robot vs human tips/keypoints (npz; what egoaero.metrics.retarget_metrics reads), one common frame
# (table), metres; robot keypoint k corresponds to human keypoint k:
#   robot_tips (T,5,3), human_tips (T,5,3) thumb..little; robot_keypoints (T,K,3), human_keypoints (T,K,3);
#   optional valid (T,) bool, the frames to score (frames with a non-finite position are skipped either way)
RETARGET_REPORT = "retarget/retarget_report.npz"
RETARGET_REPORT_KEYS = ("robot_tips", "human_tips", "robot_keypoints", "human_keypoints")
# evaluate: the policy block (JSON)
POLICY_METRICS = "evaluate/policy_metrics.json"
# score: the metrics contract JSON
METRICS = "metrics.json"
