# Stage contact_opt: adaptive contact optimization (paper appendix "Details of Adaptive Contact Optimization").
# Only replay geometry moves: object pose, object mesh and the hand articulation stay as assembled. Units: metres
# unless a key says deg/frames. Every key is required (egoaero.config.build).
enabled: true               # false: the demo passes unchanged (the paper's "w/o contact optimization" ablation)
surface_samples: 20000      # object surface samples with normals (area-weighted) for s_t(x) = (x - pi_t(x))^T n
seed: 0                     # their random generator seed
window:                     # the active window W
  max_distance: 0.04        # the thumb pulp and the nearest other fingertip pad (median signed distances) both within this
  stage_padding: 6          # frames of padding around grasp/move/place stages when a stage prior is given
  frame_ranges: []          # script-specified frames, flat [start, stop, ...] (stop exclusive); [] = every frame
contact_fraction: 0.1       # a region's contact points: this fraction of its vertices, the ones nearest the object
                            # (on the open hand's 23-vertex pads: 3 vertices, the patch a fingertip touches with)
contact_gap: 0.0005         # g for the thumb pulp and the opposing fingertip (paper: 0.5 mm)
thenar_gap: 0.0018          # g for the thenar region (paper: 1.8 mm)
region_weights: [1.0, 1.0, 0.5]   # w_k: thumb, opposing finger, thenar
thenar_max_distance: 0.01   # the thenar attracts only when it is already this close (a pinch keeps it away)
max_translation: 0.034      # Delta_max, whole-hand translation bound (paper: 34 mm)
max_rotation_deg: 0.0       # whole-hand rotation bound (paper: 0 deg, disabled; only 0 is supported)
max_finger_offset: 0.015    # local finger displacement bound (paper: 15 mm)
finger_iterations: 6        # the offsets are re-solved on the moved fingers: near an edge or a curved rim the
                            # nearest surface point changes as a pad moves, so one linear step falls short
smoothing_window: 9         # frames, triangular kernel (paper: 9), for the whole-hand translation
finger_smoothing_window: 1  # the same for the local finger offsets; 1: per frame, only tapered (the paper
                            # smooths the translation only: articulation error changes from frame to frame)
taper_frames: 6             # frames of boundary transition at each end of an active segment (paper: 6)
penetration_epsilon: 0.002  # light penetration allowed; points deeper than this are pushed back
max_pushback: 0.008         # r_max, penetration push-back bound (paper: 8 mm)
pushback_radius: 0.02       # only hand points within this of the object surface are checked for penetration
rollback_iterations: 2      # the whole-hand push-back is re-measured on the pushed hand and applied again (total
                            # <= r_max): one mean-depth push leaves the deepest points inside
finger_rollback: true       # then push each penetrating finger out locally (alpha-weighted, inside the 15 mm local
                            # bound): articulation error sinks single fingers a whole-hand push cannot free
finger_rollback_iterations: 3   # rounds of that per-finger push
rollback_alpha_max: 0.5     # with finger_rollback, the whole-hand push is measured on the points local offsets
                            # cannot move: the palm and finger vertices with chain weight below this
