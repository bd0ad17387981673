# Stage ego_motion: the head camera's trajectory from RGB-D, and the table plane. Units: metres unless a key says
# mm/px/deg. Every key is required (egoaero.config.build).
method: visual_kiss        # visual_kiss (visual keyframe odometry, KISS-ICP where features fail) | kiss_icp
scene:                     # the static background registered against
  min_range: 0.3           # Kinect-class sensors read nothing useful nearer
  max_range: 4.0
  stride: 4                # px between back-projected pixels of the ICP scan
  mask_dilate_px: 9        # hand/object masks grow by this much (mixed depth at their edges)
  min_points: 500          # fewer static points: the view is blocked, the frame is LOST (bridged offline)
gate:                      # pose-jump gate (per frame since the last placed frame): larger steps are rejected
  max_step_m: 0.03
  max_step_deg: 5.0
kiss:                      # kiss-icp, tuned for a head-mounted RGB-D camera (its defaults are LiDAR-scale)
  voxel_size: 0.02
  max_points_per_voxel: 20
  initial_threshold: 0.05
  min_motion_th: 0.002
  max_iterations: 100
  convergence: 0.0001
visual:                    # 2D features on the static background, lifted with depth, 3-point RANSAC to a keyframe
  features: orb            # orb | sift
  max_features: 1500
  sift_contrast: 0.01      # sift only: OpenCV's 0.04 finds too few corners on low-contrast surfaces
  ratio: 0.8
  ransac_iterations: 500
  inlier_mm: 10.0
  normal_deg: 45.0
  min_inliers: 15          # fewer: KISS-ICP places the frame
  min_inlier_fraction: 0.15
  keyframe_inliers: 40     # fewer inliers against the keyframe: the frame becomes the keyframe ...
  keyframe_min_inliers: 25 # ... unless its own pose rests on fewer than this
  relocalize_frames: 10    # ICP-only frames before the old keyframe is given up ...
  keyframe_pool: 8         # ... the last visually placed keyframes are tried first until one places a frame again
  bridge_icp_frames: 15    # offline: ICP stretches up to this long between visual frames are interpolated instead
  normal_step_px: 3
  seed: 0
table:                     # RANSAC plane on the static points of the first frames (world frame)
  frames: 5
  near_object: 0.4         # fit to points this close to the object when it is masked
  inlier_mm: 8.0
  trials: 300
  max_points: 20000
