# Stage quality: bounded recoverability (the paper's appendix "Details of Online Ego Data Quality Assessment").
# Units: metres, m/s, degrees, deg/s, millimetres where a key says _mm. The paper gives the formulas but no numbers
# for these constants; the defaults are this project's (see egoaero/quality/config.py).
projection:                 # x* = argmin E_contact + E_pen + E_temp + lambda ||x - x0||^2, object trajectory fixed
  delta_max: 0.025          # metres, bound on each finger's correction ||Delta H_t^f|| <= delta_max
  target_gap: 0.0005        # metres, E_contact pulls a floating pad to this gap (the contact stage's 0.5 mm)
  penetration_tolerance: 0.002  # metres, E_pen acts on hand vertices deeper inside than this
  lam: 0.05                 # lambda, weight of ||x - x0||^2 (per m^2; the contact term has unit weight)
  contact_weight: 1.0
  penetration_weight: 1.0
  temporal_weight: 0.5      # E_temp = sum_t ||Delta_t^f - Delta_{t-1}^f||^2
  iterations: 12            # sweeps; nearest surface points are re-found every sweep
recoverability:
  eps_gap: 0.003            # epsilon_g, metres: pad median gap after projection below this = contact
  eps_delta: 0.02           # epsilon_Delta, metres: a finger correction this large does not count as recovery
  candidate_gap: 0.04       # metres: fingers other than the thumb and the opposing finger are candidates when
                            # their median pad gap over the window is below this
  penetration_vertices: 20  # per frame, residual penetration = depth of the k-th deepest hand vertex
window:                     # the active manipulation window W: object motion frames, padded
  min_speed: 0.04           # m/s, object centroid speed that counts as motion
  min_angular_speed: 20.0   # deg/s
  span_frames: 3            # speeds from poses +-span frames apart
  min_motion_frames: 4      # shorter motion runs are jitter
  pad_frames: 3             # frames added each side of a motion run
  near_gap: 0.02            # metres: with no object motion at all, W = frames with a fingertip pad this close
tracking:                   # severe object tracking failure per frame (status, residuals, pose jumps)
  max_residual_mm: 5.0      # millimetres, dense residual above this
  min_inlier_ratio: 0.3     # observed frames with fewer inliers (0-1)
  max_speed: 1.5            # m/s between consecutive frames: faster is a pose jump
  max_angular_speed: 900.0  # deg/s
  max_interpolated_frames: 15  # frames: a longer unobserved (interpolated) run counts as failed
articulation:               # implausible articulation (index..little) from the joints
  flexion_min_deg: [-45.0, -30.0, -35.0]  # MCP, PIP, DIP; negative = hyperextension
  flexion_max_deg: [120.0, 170.0, 130.0]  # MCP, PIP, DIP
  abduction_max_deg: 35.0   # |MCP sideways angle|
  lateral_max_deg: 30.0     # |PIP, DIP sideways bend|
  bone_length_tolerance: 0.25  # relative change of a bone's length from its median over the sequence
score:                      # Q = exp(-alpha R_after - beta B_repair - gamma U_unresolved)
  alpha: 0.5
  beta: 1.0
  gamma: 6.0
  residual_scale: 0.005     # metres, R_after = (residual gap + residual penetration) / residual_scale
  accept_score: 0.55        # Q >= accept_score: accept (set on bench/quality.py --split tune, never on heldout)
  repair_score: 0.3         # Q >= repair_score: repairable; below: recapture
contact_fraction: 0.1       # a pad's gap: mean signed distance of this fraction of its vertices nearest the object
                            # (the contact points; the same statistic as contact.contact_fraction)
surface_samples: 20000      # object surface samples for signed distances
seed: 0                     # surface sampling seed
plots: true                 # write gaps.png, corrections.png, summary.png next to quality.json
