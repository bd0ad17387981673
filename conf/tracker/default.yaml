# Stage track_object: asset-free 6-DoF object tracking (paper: coarse pose initialisation + keyframe memory-pool
# pose optimisation). Units: metres unless a key says mm/px/deg. Every key is required (egoaero.config.build).
method: memory_pool        # memory_pool | frame_to_frame | icp | icp_open3d (the baselines it is measured against)
memory_neighbours: 2       # E_geo also between each memory frame and its 2 nearest-view memory frames
ego_motion: true           # the motion prior holds a still object still in the world (stage ego_motion's camera)
fill_gaps: true            # offline: poses for hidden stretches between tracked frames, status INTERPOLATED
max_gap: 30                # frames: the longest gap plain interpolation fills; one the palm explains may be longer
gaps:                      # a hidden stretch explained by the palm: carried, picked up or put down inside it
  carried_deg: 15.0        # the explanation lands within this rotation and origin distance of the observed end
  carried_mm: 30.0
  anchor_search: 3         # observed frames searched past a gap's end for one with a hand estimate
observation:
  margin_px: 24
  erode_px: 2
  hand_dilate_px: 3
  sliver_points: 60        # fewer points than this after band and erosion: cut again, hand pixels only removed
  max_depth_jump: 0.03
  hand_surface_mm: 6.0     # object-mask points this close to stage hand's corrected mesh are not object points (0: off)
  sample_points: 600
  scene_stride: 4          # the full frame outside object and hand in 4x4-pixel blocks (re-localisation check) ...
  scene_margin_px: 8       # ... clear of both masks by 8 px (ragged borders)
coarse:
  features: sift           # sift | orb
  max_features: 400
  ratio: 0.8
  ransac_iterations: 1000
  inlier_mm: 5.0
  normal_deg: 30.0
  min_inliers: 8
  min_inlier_fraction: 0.25
  seed: 0
memory_pool:
  alpha_v: 1.0
  alpha_d: 0.5
  alpha_theta: 0.5
  alpha_h: 1.0
  insert_threshold: 0.5
  min_view_deg: 5.0
  complementarity_deg: 20.0
  beta_o: 1.0
  beta_r: 0.5
  beta_q: 0.2
  top_k: 8
  max_keyframes: 40
  overlap_depth_mm: 15.0
  match_consistency_mm: 5.0
pose_graph:
  weights: {feat: 1.0, geo: 1.0, sdf: 0.5, mask: 0.05, pose: 0.03}
  kernel: huber
  feat_scale_mm: 5.0
  geo_scale_mm: 3.0
  sdf_scale_mm: 3.0
  mask_scale_px: 3.0
  pose_scale_mm: 10.0
  pose_scale_deg: 5.0
  geo_gate_mm: 20.0
  geo_normal_deg: 45.0
  iterations: 6
  memory_stride: 2
  damping: 1.0e-4
  featureless_rotation_prior: 30.0  # a resting object without a feature consensus: its rotation held this much firmer
  max_step_deg: 10.0
  max_step_mm: 20.0
  stop_deg: 0.01
  stop_mm: 0.01
object_field:            # the online TSDF object field Omega (E_sdf, E_mask; fused cloud for reconstruction)
  voxel_size: 0.004
  truncation: 0.012
  extent_factor: 2.5
  min_extent: 0.12
  max_extent: 0.45
  max_dims: 112
  mask_model_points: 300
gates:
  min_points: 60
  init_min_area: 800
  init_min_depth_ratio: 0.6
  jump_deg: 30.0
  jump_mm: 20.0
  min_inlier_ratio: 0.7
  min_field_known: 0.25
  min_field_known_points: 40      # ... or this many known points: inliers judged by the field
  max_residual_mm: 6.0
  reloc_min_inliers: 12
  reloc_min_inlier_ratio: 0.85    # a re-acquisition needs more of its points on the model than tracking
  reloc_min_surface: 0.15         # ... and this share of the keyframes' median visible surface (m²): not a sliver
  reloc_max_seen_through: 0.2     # a re-localised model over pixels showing the scene behind it: not the pose
  seen_through_mm: 10.0
  reloc_after_frames: 3
  reloc_turns_deg: [45.0, 90.0, 135.0, 180.0]  # re-localisation without features or hand: turns about
  reloc_hypotheses: 2                          # each camera axis, the best 2 (by the field) optimised
  rest_mm: 3.0             # the tracked origin still in the world within this and no carry: resting
  still_deg: 1.0
  still_mm: 2.0
  recheck_deg: 5.0                # a feature consensus this far from the motion prediction is checked
  recheck_mm: 5.0                 # against a start from the prediction
  tie_inliers: 0.03
  tie_residual: 1.25
  reacquire_shift_mm: 15.0
  reloc_search_mm: 60.0           # ... and placed where the field fits the frame best (translation searched this
  reloc_search_steps_mm: [15.0, 5.0, 2.0]   # far, coarse to fine, with 150 of the frame's points)
  reloc_search_points: 150
  insert_min_inliers: 0.9
  insert_min_surface: 0.15        # share of the memory frames' median visible surface a new memory frame shows
  insert_min_feature_inliers: 8   # feature matches to memory frames agreeing with the pose ...
  insert_overlap_deg: 45.0        # ... that share the view this closely; with none, to the previous frame ...
  insert_min_chain: 3             # ... once this many frames in a row were tracked since a re-localisation
hand_prior:                # a grasped object follows the palm (stage hand's corrected joints) across hidden stretches
  enabled: true
  smooth_frames: 1         # the palm's keypoints averaged over this many frames either side (estimator jitter)
  window: 6
  carried_mm: 15.0         # the object's origin within this of where the palm carried it ...
  carried_ratio: 0.35      # ... or within this share of how far the palm carried it (world frame)
  release_after: 2         # consecutive failed carry tests that end a carry
  min_motion_mm: 10.0      # the palm must carry the object's origin this far over the window
icp:                       # the point-to-plane ICP baselines (tracker.method=icp, and icp_open3d on Open3D: the
                           # optional extra, pip install open3d): the plain peer, frame-to-model
  max_correspondence: 0.015  # nearest-neighbour pairs within 15 mm
  iterations: 20
  convergence: 0.0001
  model_voxel: 0.003       # the frame's surface and the model: one point per 3 mm voxel
  normal_radius: 0.003     # the frame's image-space normals (orient the model's PCA normals; the optional gate)
  pca_normal_radius: 0.01  # the model's PCA normals (icp_open3d: both clouds')
  max_normal_angle: 180.0  # 180: no normal gate (the plain peer); e.g. 30 for a KinectFusion-style gate
  max_model_points: 20000
  model_rebuild_every: 1
  min_points: 50
  kernel: l2               # l2: no robust weights (the plain peer); huber | cauchy | tukey with kernel_scale
  kernel_scale: 0.005
  min_inlier_ratio: 0.3
