# Stage retarget (and later build_task / the simulation task): the robot hand and how the human hand maps onto it.
hand: auto                  # inspire_right | inspire_left | auto (the demo's hand side); ManiSkill's
                            # floating_inspire_hand_* agent, URDF from mani-skill's assets
retarget:                   # position retargeting of the finger joints; the wrist comes from the palm frame
  tip_weight: 1.0           # weight of each fingertip residual (m^2)
  keypoint_weight: 0.5      # weight of each intermediate keypoint (thumb MCP/IP, finger PIPs); tips alone retarget
                            # the Inspire hand poorly (dex-retargeting issue #63)
  temporal_weight: 0.02     # lambda_t of ||q_t - q_{t-1}||^2 (per rad^2)
  damping: 0.0001           # Levenberg-Marquardt damping
  iterations: 25            # solver sweeps over all frames at once
  smoothing_window: 5       # frames, the sequence-level pass over the palm pose and the finger joints (odd; 1 = off)
  limit_tolerance: 0.001    # radians: a joint this close to a limit that the fit pushes past marks the finger out of range
