sequences:
  demo_mug:
    path: data/demo_mug
  demo_bottle:
    path: data/demo_bottle
  demo_box:
    path: data/demo_box
synth_sequences:
  demo_mug:
    object: mug
    motion: pick_place
    hard: false
    seed_offset: 0
  demo_bottle:
    object: bottle
    motion: pour
    hard: false
    seed_offset: 1
  demo_box:
    object: box
    motion: push
    hard: true
    seed_offset: 2
synth:
  seed: 0
  frames: 120
  width: 640
  height: 480
  fps: 30.0
  focal: 605.0
  contact_gap: 0.001
  palm_clearance: 0.003
  contact_threshold: 0.002
  distractors:
  - 2
  - 3
  rgb_noise: 2.0
  ambient: 0.45
  surface_samples: 20000
  head:
    height:
    - 0.4
    - 0.6
    pitch_deg:
    - 30.0
    - 60.0
    translation_range:
    - 0.05
    - 0.15
    rotation_range_deg:
    - 5.0
    - 15.0
    jitter_translation: 0.0008
    jitter_rotation_deg: 0.1
  depth:
    sigma0: 0.0005
    k: 0.0015
    edge_jump: 0.02
    edge_drop_prob: 0.7
    dropout_blobs: 4
    dropout_pixel_prob: 0.002
    min_range: 0.15
    max_range: 4.0
  estimator:
    articulation_deg: 4.0
    global_rotation_deg: 2.0
    depth_bias:
    - 0.02
    - 0.05
    depth_jitter: 0.004
    lateral_jitter: 0.0015
    missing_fraction: 0.04
  hard:
    occlusion_frames: 10
    ragged_px: 3
    bleed_px: 6
    missed_mask_frames: 3
ingest:
  check_frames: true
hand:
  provider: given
  hawor_file: hand/hawor.npz
  mano_model_path: ''
  flat_hand_mean: true
  device: cpu
  max_gap: 8
  fit:
    iterations: 30
    articulation_prior: 0.02
  depth_correction:
    enabled: true
    window_px: 2
    facing_cos: 0.2
    front_tolerance: 0.006
    zbuffer_px: 2
    occlusion_margin: 0.015
    gate: 0.08
    kernel: cauchy
    kernel_scale: 0.004
    inlier_threshold: 0.01
    min_inliers: 40
    iterations: 4
    smoothing:
      window: 5
      outlier: 0.01
slam:
  method: visual_kiss
  scene:
    min_range: 0.3
    max_range: 4.0
    stride: 4
    mask_dilate_px: 9
    min_points: 500
  gate:
    max_step_m: 0.03
    max_step_deg: 5.0
  kiss:
    voxel_size: 0.02
    max_points_per_voxel: 20
    initial_threshold: 0.05
    min_motion_th: 0.002
    max_iterations: 100
    convergence: 0.0001
  visual:
    features: orb
    max_features: 1500
    sift_contrast: 0.01
    ratio: 0.8
    ransac_iterations: 500
    inlier_mm: 10.0
    normal_deg: 45.0
    min_inliers: 15
    min_inlier_fraction: 0.15
    keyframe_inliers: 40
    keyframe_min_inliers: 25
    relocalize_frames: 10
    keyframe_pool: 8
    bridge_icp_frames: 15
    normal_step_px: 3
    seed: 0
  table:
    frames: 5
    near_object: 0.4
    inlier_mm: 8.0
    trials: 300
    max_points: 20000
tracker:
  method: memory_pool
  memory_neighbours: 2
  ego_motion: true
  fill_gaps: true
  max_gap: 30
  gaps:
    carried_deg: 15.0
    carried_mm: 30.0
    anchor_search: 3
  observation:
    margin_px: 24
    erode_px: 2
    hand_dilate_px: 3
    sliver_points: 60
    max_depth_jump: 0.03
    hand_surface_mm: 6.0
    sample_points: 600
    scene_stride: 4
    scene_margin_px: 8
  coarse:
    features: sift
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
    weights:
      feat: 1.0
      geo: 1.0
      sdf: 0.5
      mask: 0.05
      pose: 0.03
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
    damping: 0.0001
    featureless_rotation_prior: 30.0
    max_step_deg: 10.0
    max_step_mm: 20.0
    stop_deg: 0.01
    stop_mm: 0.01
  object_field:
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
    min_field_known_points: 40
    max_residual_mm: 6.0
    reloc_min_inliers: 12
    reloc_min_inlier_ratio: 0.85
    reloc_min_surface: 0.15
    reloc_max_seen_through: 0.2
    seen_through_mm: 10.0
    reloc_after_frames: 3
    reloc_turns_deg:
    - 45.0
    - 90.0
    - 135.0
    - 180.0
    reloc_hypotheses: 2
    rest_mm: 3.0
    still_deg: 1.0
    still_mm: 2.0
    recheck_deg: 5.0
    recheck_mm: 5.0
    tie_inliers: 0.03
    tie_residual: 1.25
    reacquire_shift_mm: 15.0
    reloc_search_mm: 60.0
    reloc_search_steps_mm:
    - 15.0
    - 5.0
    - 2.0
    reloc_search_points: 150
    insert_min_inliers: 0.9
    insert_min_surface: 0.15
    insert_min_feature_inliers: 8
    insert_overlap_deg: 45.0
    insert_min_chain: 3
  hand_prior:
    enabled: true
    smooth_frames: 1
    window: 6
    carried_mm: 15.0
    carried_ratio: 0.35
    release_after: 2
    min_motion_mm: 10.0
  icp:
    max_correspondence: 0.015
    iterations: 20
    convergence: 0.0001
    model_voxel: 0.003
    normal_radius: 0.003
    pca_normal_radius: 0.01
    max_normal_angle: 180.0
    max_model_points: 20000
    model_rebuild_every: 1
    min_points: 50
    kernel: l2
    kernel_scale: 0.005
    min_inlier_ratio: 0.3
recon:
  method: neural
  refine: none
  refine_mesh: ''
  mesh_resolution: 96
  frame_stride: 0
  view_margin_px: 160
  neural:
    frequencies: 6
    hidden: 64
    layers: 3
    truncation: 0.01
    pixel_stride: 2
    rays_per_step: 1024
    object_ray_share: 0.5
    surface_samples: 4
    free_samples: 4
    eikonal_points: 1024
    iterations: 1500
    learning_rate: 0.005
    margin: 0.2
    hull_band_px: 2
    weights:
      surf: 10.0
      free: 1.0
      occ: 1.0
      rgb: 0.1
      eik: 0.1
      support: 1.0
      sym: 3.0
    refine_poses: false
    pose_learning_rate: 0.001
    pose_warmup: 0.2
    symmetry:
      enabled: true
      bin_mm: 4.0
      min_bin_points: 20
      min_arc_deg: 120.0
      inlier_mm: 1.5
      min_inliers: 0.6
      sphere_min_inliers: 0.8
      turns: 24
      carve_margin_mm: 2.0
      max_carved: 0.1
      max_points: 6000
      normal_neighbours: 16
      seed: 0
    mirror:
      enabled: true
      sample_points: 2000
      pairs: 200000
      direction_bins: 2000
      offset_bin_mm: 3.0
      normal_deg: 20.0
      neighbours: 16
      max_variation: 0.05
      candidates: 24
      offset_reach_mm: 10.0
      iterations: 5
      inlier_mm: 2.0
      min_support: 0.2
      max_planes: 3
      min_angle_deg: 60.0
      carve_margin_mm: 2.0
      max_carved: 0.1
      max_points: 6000
      seed: 0
    tube:
      enabled: true
      seeds: 600
      neighbourhood_mm: 8.0
      min_turn_deg: 5.0
      slab_mm: 2.5
      reach_mm: 50.0
      iterations: 3
      inlier_mm: 1.5
      min_points: 10
      min_arc_deg: 100.0
      max_gap_deg: 20.0
      max_gap_mm: 3.0
      max_radius_mm: 60.0
      min_share: 0.2
      part_share: 0.2
      step_deg: 10.0
      carve_margin_mm: 2.0
      max_carved: 0.1
      max_points: 6000
      seed: 0
    prior_offset_mm: 2.0
    prior_free_mm: 0.0
    convex_bound: false
    convex_margin_mm: 3.0
    convex_points: 6000
    device: cpu
    seed: 0
  support:
    enabled: true
    inlier_mm: 3.0
    min_points: 300
    min_inlier_share: 0.6
    contact_mm: 20.0
    max_points: 5000
    trials: 200
    seed: 0
  tsdf:
    voxel_size: 0.002
    truncation: 0.008
    extent_factor: 1.6
  align:
    samples: 4000
    iterations: 40
    kernel_mm: 2.0
    trim: 0.9
    stop_rel: 1.0e-05
    seed: 0
  coacd:
    threshold: 0.08
    max_convex_hull: 16
    seed: 0
assemble:
  object_smoothing_frames: 5
  hand_smoothing_frames: 5
contact:
  enabled: true
  surface_samples: 20000
  seed: 0
  window:
    max_distance: 0.04
    stage_padding: 6
    frame_ranges: []
  contact_fraction: 0.1
  contact_gap: 0.0005
  thenar_gap: 0.0018
  region_weights:
  - 1.0
  - 1.0
  - 0.5
  thenar_max_distance: 0.01
  max_translation: 0.034
  max_rotation_deg: 0.0
  max_finger_offset: 0.015
  finger_iterations: 6
  smoothing_window: 9
  finger_smoothing_window: 1
  taper_frames: 6
  penetration_epsilon: 0.002
  max_pushback: 0.008
  pushback_radius: 0.02
  rollback_iterations: 2
  finger_rollback: true
  finger_rollback_iterations: 3
  rollback_alpha_max: 0.5
quality:
  projection:
    delta_max: 0.025
    target_gap: 0.0005
    penetration_tolerance: 0.002
    lam: 0.05
    contact_weight: 1.0
    penetration_weight: 1.0
    temporal_weight: 0.5
    iterations: 12
  recoverability:
    eps_gap: 0.003
    eps_delta: 0.02
    candidate_gap: 0.04
    penetration_vertices: 20
  window:
    min_speed: 0.04
    min_angular_speed: 20.0
    span_frames: 3
    min_motion_frames: 4
    pad_frames: 3
    near_gap: 0.02
  tracking:
    max_residual_mm: 5.0
    min_inlier_ratio: 0.3
    max_speed: 1.5
    max_angular_speed: 900.0
    max_interpolated_frames: 15
  articulation:
    flexion_min_deg:
    - -45.0
    - -30.0
    - -35.0
    flexion_max_deg:
    - 120.0
    - 170.0
    - 130.0
    abduction_max_deg: 35.0
    lateral_max_deg: 30.0
    bone_length_tolerance: 0.25
  score:
    alpha: 0.5
    beta: 1.0
    gamma: 6.0
    residual_scale: 0.005
    accept_score: 0.55
    repair_score: 0.3
  contact_fraction: 0.1
  surface_samples: 20000
  seed: 0
  plots: true
robot:
  hand: auto
  retarget:
    tip_weight: 1.0
    keypoint_weight: 0.5
    temporal_weight: 0.02
    damping: 0.0001
    iterations: 80
    smoothing_window: 5
    limit_tolerance: 0.001
    wrist_position_weight: 0.05
    wrist_rotation_weight: 0.0005
    grasp: false
    contact_weight: 4.0
    contact_squeeze: 0.006
    clearance: 0.002
    clearance_weight: 1.0
    clearance_points: 48
  object:
    density: 400.0
    static_friction: 1.0
    dynamic_friction: 0.8
    restitution: 0.0
    min_mass: 0.02
  task:
    contact_tolerance: 0.002
    contact_bridge: 4
    min_contact_frames: 3
  env:
    sim_backend: physx_cpu
    substeps: 4
    contact_offset: 0.005
    solver_position_iterations: 15
    max_depenetration_velocity: 0.3
    velocity_feedforward: true
    future_frames: 3
    object_position_noise: 0.005
    object_yaw_noise_deg: 5.0
    friction_range:
    - 0.7
    - 1.2
    shape_points: 128
    shape_radius: 0.15
    max_object_position_error: 0.08
    max_object_rotation_error_deg: 60.0
    max_hand_error: 0.12
    max_penetration: 0.015
    rewards:
      w_wrist: 0.4
      w_finger: 0.5
      w_smooth: 0.1
      lambda_p: 400.0
      lambda_R: 4.0
      lambda_v: 1.0
      lambda_k: 1000.0
      lambda_a: 0.1
      lambda_tau: 0.01
      eta_I: 0.4
      eta_o: 0.4
      eta_c: 0.15
      eta_res: 0.05
      mu_p: 400.0
      mu_R: 4.0
      mu_v: 1.0
      mu_d: 10000.0
      mu_F: 0.5
      mu_res: 1.0
policy:
  kind: replay
  seeds: 10
  seed: 0
  video: none
  tracking:
    bounds:
      root_position: 0.02
      root_rotation: 0.15
      joints: 0.25
    random_start: true
  residual:
    bounds:
      root_position: 0.015
      root_rotation: 0.1
      joints: 0.3
    random_start: true
  ppo:
    num_envs: 8
    total_steps: 120000
    rollout_steps: 50
    epochs: 5
    minibatches: 4
    learning_rate: 0.0003
    gamma: 0.95
    gae_lambda: 0.95
    clip_coef: 0.2
    value_coef: 0.5
    entropy_coef: 0.0
    max_grad_norm: 0.5
    target_kl: 0.05
    hidden:
    - 256
    - 256
    init_log_std: -1.0
    checkpoint_every: 5
    torch_threads: 1
    device: cpu
score:
  auc_max_distance: 0.1
  mesh_samples: 20000
  mesh_seed: 0
  fscore_threshold: 0.005
  contact_tolerance: 0.002
  policy:
    rot_deg: 30.0
    trans_cm: 3.0
    joint_cm: 8.0
    fingertip_cm: 6.0
experiment_name: default
