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
# hand: corrected mesh vertices (T,V,3) float32, camera frame, metres, NaN where not valid; interpolated (T,) bool,
# frames filled across a short gap (they are valid too)
HAND_VERTICES = "hand/vertices.npy"
HAND_INTERPOLATED = "hand/interpolated.npy"
# hand mesh (npz): faces (F,3) int; label (V,) int egoaero.hand.skeleton.Region; finger (V,) int 0..4 thumb..little,
# -1 palm; chain_weight (V,) float in [0,1] (finger-chain weight alpha); model () str, the model that produced
# the vertices (open_hand | open_hand_fit | mano | none)
HAND_MESH = "hand/mesh.npz"
# hand depth correction (npz): delta (T,3) the applied translation Delta p_t, camera frame, metres (NaN where not
# valid); delta_raw (T,3) the per-frame estimate before temporal smoothing (NaN where not trusted); inliers (T,)
# int, candidates (T,) int visible vertices with an observed depth
HAND_CORRECTION = "hand/depth_correction.npz"
# hand MANO parameters (npz, only when MANO produced the vertices): pose (T,48) radians, betas (10,) the mean
# shape beta-bar, transl (T,3) metres camera frame, depth correction applied
HAND_MANO = "hand/mano.npz"
# ego_motion: (T,4,4) camera-to-world poses, metres (world = the first camera frame); the same in TUM format
# (timestamps = frame / fps) for evo; report (npz): source (T,) int8 egoaero.slam.ego_motion.PoseSource, inliers (T,)
# int visual RANSAC inliers, points (T,) int static scan size; table plane (npz, world frame, normal up toward the
# camera): normal (3,), offset () metres (absent when no plane was found)
CAMERA_POSES = "ego_motion/camera_poses.npy"
CAMERA_TUM = "ego_motion/camera_poses.tum"
CAMERA_REPORT = "ego_motion/report.npz"
TABLE_PLANE = "ego_motion/table_plane.npz"
# assemble: the hand-object demo in the table frame (docs/demo_format.md): arrays (npz) and header (JSON)
DEMO = "assemble/demo.npz"
DEMO_HEADER = "assemble/demo.json"
# contact_opt: per-frame gaps and corrections (npz; what egoaero.metrics.contact_metrics reads). Fingers are
# thumb, index, middle, ring, little; gaps are signed distances to the object surface (> 0 floating, < 0
# penetrating), NaN where there is no hand:
#   gaps_before (T,5), gaps_after (T,5) float, metres; grasp (T,) bool, the grasp (active manipulation) frames;
#   opposing_finger (T,) int, 1..4 on grasp frames; penetration_after (T,) or (T,V) float >= 0, metres;
#   wrist_before (T,3), wrist_after (T,3) float, metres, one common frame (table)
CONTACT_REPORT = "contact_opt/contact_report.npz"
# contact_opt: the optimized demo, the assemble format (docs/demo_format.md) with only hand_vertices/hand_joints
# changed; its header adds contact_optimization {enabled, applied, skipped, active_frames, source}
CONTACT_DEMO = "contact_opt/demo.npz"
CONTACT_DEMO_HEADER = "contact_opt/demo.json"
CONTACT_REPORT_KEYS = ("gaps_before", "gaps_after", "grasp", "opposing_finger", "penetration_after",
                       "wrist_before", "wrist_after")
# quality: the decision report (JSON: decision, score, terms, per-finger states, failure attribution)
QUALITY_REPORT = "quality/quality.json"
# quality per-frame diagnostics (npz), fingers thumb..little, metres: gaps_before, gaps_after (T,5) pad median
# signed distances before/after the bounded projection; correction (T,5,3) Delta H_t^f table frame, correction_norm
# (T,5); recoverable (T,5) bool; state (T,5) int8 egoaero.quality.score.ContactState; window, moving, track_failure,
# articulation_failure, motion_without_contact (T,) bool; penetration_before/after (T,); candidates (5,) bool; q_rec
# (5,); gaps_contact_opt (T,5) when contact_opt ran
QUALITY_DIAGNOSTICS = "quality/diagnostics.npz"
# quality report images (PNG): gaps per finger over time, corrections and contact states, a summary page
QUALITY_GAPS_PLOT = "quality/gaps.png"
QUALITY_CORRECTIONS_PLOT = "quality/corrections.png"
QUALITY_SUMMARY_PLOT = "quality/summary.png"
# retarget: robot vs human tips/keypoints (npz; what egoaero.metrics.retarget_metrics reads), one common frame
# (table), metres; robot keypoint k corresponds to human keypoint k:
#   robot_tips (T,5,3), human_tips (T,5,3) thumb..little; robot_keypoints (T,K,3), human_keypoints (T,K,3);
#   optional valid (T,) bool, the frames to score (frames with a non-finite position are skipped either way)
RETARGET_REPORT = "retarget/retarget_report.npz"
# retarget: the robot reference trajectory (npz: qpos (T,D) radians/metres in URDF order, joint_names (D,),
# root_qpos (T,6), finger_qpos (T,6), finger_joints (6,), base_poses (T,4,4) table frame, valid (T,),
# in_range (T,5)) and its JSON header (robot hand, URDF, agent, hand-to-robot offset, settings)
RETARGET_REFERENCE = "retarget/reference.npz"
RETARGET_HEADER = "retarget/retarget.json"
RETARGET_REPORT_KEYS = ("robot_tips", "human_tips", "robot_keypoints", "human_keypoints")
# build_task: the self-contained task directory (egoaero.robot.task): task.json, object_visual.obj,
# collision/part_*.obj, reference.npz
TASK_DIR = "build_task"
TASK_HEADER = "build_task/task.json"
TASK_REFERENCE = "build_task/reference.npz"
# train_tracking (egoaero.pipeline.train_tracking): the stage I policy checkpoint (torch, egoaero.policy.ppo) and
# its learning curve (JSON: curve [{iteration, steps, seconds, steps_per_s, reward, reward_<term>, success, ...}])
TRACKING_POLICY = "train_tracking/policy.pt"
TRACKING_CURVE = "train_tracking/curve.json"
# train_residual: the stage II residual policy and its learning curve (the same formats)
RESIDUAL_POLICY = "train_residual/policy.pt"
RESIDUAL_CURVE = "train_residual/curve.json"
# evaluate: the policy block (JSON)
POLICY_METRICS = "evaluate/policy_metrics.json"
# evaluate: per-rollout records (JSON: kind, rollouts [{seed, E_r, E_t, E_j, E_ft, success, steps, seconds}]) and
# trajectories (npz: seeds (R,), object_poses (R,S,4,4), keypoints (R,S,K,3) table frame, frames (R,S))
POLICY_ROLLOUTS = "evaluate/rollouts.json"
POLICY_TRAJECTORIES = "evaluate/trajectories.npz"
# evaluate with policy.video: the first rollout rendered (MP4, the task's frame rate)
POLICY_VIDEO = "evaluate/rollout.mp4"
# score: the metrics contract JSON
METRICS = "metrics.json"
