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
