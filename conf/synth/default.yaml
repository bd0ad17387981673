# Synthetic egocentric RGB-D demos (egoaero synth, DVC stage `synth`). Units: metres, degrees, pixels.
seed: 0              # base seed; each sequence adds its own offset
frames: 120
width: 640
height: 480
fps: 30.0
focal: 605.0         # pixels, fx = fy (a RealSense/Kinect-like 640x480 camera)
contact_gap: 0.001   # a finger stops closing this close to the object surface
palm_clearance: 0.003
contact_threshold: 0.002   # gt contacts: a fingertip pad within this distance while grasping
distractors: [2, 3]
rgb_noise: 2.0       # std, 8-bit levels (0 = off)
ambient: 0.45
surface_samples: 20000
head:
  height: [0.40, 0.60]            # camera above the table
  pitch_deg: [30.0, 60.0]         # looking down
  translation_range: [0.05, 0.15] # head translation extent over the clip
  rotation_range_deg: [5.0, 15.0]
  jitter_translation: 0.0008
  jitter_rotation_deg: 0.1
depth:
  sigma0: 0.0005     # sigma(z) = sigma0 + k z^2
  k: 0.0015
  edge_jump: 0.02
  edge_drop_prob: 0.7
  dropout_blobs: 4
  dropout_pixel_prob: 0.002
  min_range: 0.15
  max_range: 4.0
estimator:           # what a monocular hand estimator gives (hand/estimates.npz)
  articulation_deg: 4.0
  global_rotation_deg: 2.0
  depth_bias: [0.02, 0.05]
  depth_jitter: 0.004
  lateral_jitter: 0.0015
  missing_fraction: 0.04
hard:                # `--hard`: what real recordings do to trackers
  occlusion_frames: 10
  ragged_px: 3
  bleed_px: 6
  missed_mask_frames: 3
