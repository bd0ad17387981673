# Stage hand: camera-frame hand mesh and joints per frame, with the paper's RGB-D global translation correction.
# Units: metres unless a key says px/frames/deg. Every key is required (egoaero.config.build).
provider: given            # given (hand/estimates.npz) | hawor_file (HaWoR MANO output) | gt (oracle: gt/hand_*.npy)
hawor_file: hand/hawor.npz # hawor_file: npz relative to the sequence folder (or absolute): global_orient (T,3),
                           # hand_pose (T,45), betas (T,10), transl (T,3) camera frame, valid (T,) optional
mano_model_path: ""        # MANO_RIGHT.pkl / MANO_LEFT.pkl or their folder ("" = none: MANO parameters unused
                           # by `given`, refused by `hawor_file`); needs pip install 'egoaero[mano]'
flat_hand_mean: true       # MANO poses are absolute (a zero hand pose is the flat hand), as HaWoR writes them
device: cpu                # torch device for MANO forward kinematics
max_gap: 8                 # frames: missing runs this long or shorter are interpolated (flagged); longer stay invalid
fit:                       # OpenHand fitted to joints-only estimates (global pose + articulation, least squares)
  iterations: 30           # Gauss-Newton (scipy least_squares) evaluations per frame, at most
  articulation_prior: 0.02 # metres of joint error one radian of articulation costs (resolves twist ambiguity)
depth_correction:          # Delta p_t: whole-hand translation from the RGB-D depth (translation only)
  enabled: true
  window_px: 2             # depth queried in a (2w+1)^2 px neighbourhood of each projected vertex (median)
  facing_cos: 0.2          # a vertex is visible when its normal faces the camera: cos(normal, -ray) above this
  front_tolerance: 0.006   # z-buffer of the predicted mesh: a vertex this far behind the front surface is hidden
  zbuffer_px: 2            # z-buffer splat radius, px (vertices are points; the radius closes the gaps)
  occlusion_margin: 0.015  # observed depth this far in front of the (corrected) vertex: occluded (object, other)
  gate: 0.08               # residuals beyond this are not hand: without a hand mask this is the only gating
  kernel: cauchy           # robust kernel of the IRLS (egoaero.geometry.robust: huber | cauchy | tukey | l2)
  kernel_scale: 0.004      # kernel scale, metres
  inlier_threshold: 0.01   # |residual| under this after the fit counts as an inlier
  min_inliers: 40          # fewer inliers: the frame's own Delta p is not trusted (it takes its neighbours')
  iterations: 4            # re-association rounds (project, query depth, IRLS) per frame
  smoothing:               # robust temporal smoother of Delta p_t
    window: 5              # frames (odd); 1 = per-frame values (only gaps are filled)
    outlier: 0.01          # a Delta p this far from its window's median is left out of the window's mean
                           # (frames without enough inliers take the value interpolated from their neighbours)
