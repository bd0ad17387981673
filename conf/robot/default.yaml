# Stage retarget (and later build_task / the simulation task): the robot hand and how the human hand maps onto it.
hand: auto                  # inspire_right | inspire_left | auto (the demo's hand side); ManiSkill's
                            # floating_inspire_hand_* agent, URDF from mani-skill's assets
retarget:                   # position retargeting of the finger and root joints; the wrist is anchored at the palm frame
  tip_weight: 1.0           # weight of each fingertip residual (m^2)
  keypoint_weight: 0.5      # weight of each intermediate keypoint (thumb MCP/IP, finger PIPs); tips alone retarget
                            # the Inspire hand poorly (dex-retargeting issue #63)
  temporal_weight: 0.02     # lambda_t of ||q_t - q_{t-1}||^2 (per rad^2)
  damping: 0.0001           # Levenberg-Marquardt damping
  iterations: 80            # solver sweeps over all frames at once (the frames couple through the temporal term:
                            # 25 left robot-reachable hands 1.7 mm off, 80 0.6 mm)
  smoothing_window: 5       # frames, the sequence-level pass over the palm pose and the finger joints (odd; 1 = off)
  limit_tolerance: 0.001    # radians: a joint this close to a limit that the fit pushes past marks the finger out of range
  wrist_position_weight: 0.05    # per m^2: the root's pull toward the palm-aligned pose (4.5 cm costs as much as
                                 # one fingertip 1 cm off); very large = the wrist fixed on the palm frame
  wrist_rotation_weight: 0.0005  # per rad^2 (0.45 rad costs as much as one fingertip 1 cm off)
  grasp: false              # grasp-aware retargeting (egoaero/robot/grasp.py): the fingertips in contact
                            # (robot.task.contact_tolerance) aim contact_squeeze inside the object with contact_weight,
                            # the other collision surfaces keep `clearance` outside it. Off: measured on the demos'
                            # replay, it did not make the hand hold the object (README, Retargeting)
  contact_weight: 4.0       # fingertip weight multiplier of the fingers in contact
  contact_squeeze: 0.006    # metres: their targets lie this far inside the object surface, so the drive presses
  clearance: 0.002          # metres: the hand's other collision surfaces (link convex hulls) stay this far outside
  clearance_weight: 1.0     # weight of each hull point's clearance residual (0 = off)
  clearance_points: 48      # points sampled on each link's convex hull
object:                     # the reconstructed object's simulation body (build_task)
  density: 400.0            # kg/m^3, mass = density x mesh volume (everyday hand-held objects are often hollow)
  static_friction: 1.0
  dynamic_friction: 0.8
  restitution: 0.0
  min_mass: 0.02            # kg, a floor for thin or badly closed reconstructions
task:
  contact_tolerance: 0.002  # metres: a finger whose gap after contact optimization is below this is in contact
  contact_bridge: 4         # frames: shorter breaks in a finger's contact are bridged (the per-frame gap flickers
                            # around the tolerance; the stage II reward and penetration check follow finger_contact)
  min_contact_frames: 3     # frames: shorter contact runs are dropped
env:                        # the ManiSkill task EgoAeroTrack-v1 (egoaero/robot/env.py)
  sim_backend: physx_cpu    # physx_cuda with many parallel envs on a GPU
  substeps: 4               # simulation steps per control step; control runs at the demo's frame rate
  contact_offset: 0.005     # metres, PhysX contact generation distance (ManiSkill's default 0.02 generates far more
                            # contact pairs with a hand near the table and a many-part object)
  solver_position_iterations: 15  # PhysX TGS position iterations (ManiSkill's default)
  max_depenetration_velocity: 0.3  # m/s: a hand and an object that start overlapping separate gently (PhysX's
                                   # default throws the hand metres away in one step)
  velocity_feedforward: true      # the drives' velocity targets follow the joint targets' rate of change: a
                                   # position-only PD lags a moving target by v x damping / stiffness (3 cm for
                                   # the root at 0.3 m/s)
  future_frames: 3          # reference frames ahead in the observation
  object_position_noise: 0.005   # metres, uniform x/y offset of the object at reset (rollout seeds)
  object_yaw_noise_deg: 5.0      # degrees, uniform yaw of the object at reset
  friction_range: [0.7, 1.2]     # the object's static friction per episode (dynamic = 0.8 x static)
  shape_points: 128         # object shape code: distances from fixed basis points (basis point set)
  shape_radius: 0.15        # metres, the ball the basis points are drawn in (object frame)
  max_object_position_error: 0.08    # metres: early termination thresholds
  max_object_rotation_error_deg: 60.0
  max_hand_error: 0.12      # metres, mean fingertip distance to the human reference
  max_penetration: 0.015    # metres, a robot keypoint this deep inside the object outside reference contact
  rewards:                  # the paper's reward forms; the weights and scales are this project's
    w_wrist: 0.4
    w_finger: 0.5
    w_smooth: 0.1
    lambda_p: 400.0         # per m^2: 5 cm wrist error -> exp(-1)
    lambda_R: 4.0           # per rad^2
    lambda_v: 1.0           # per (m/s)^2
    lambda_k: 1000.0        # per m^2, each keypoint
    lambda_a: 0.1           # action change
    lambda_tau: 0.01        # per W, |torque x joint velocity|_1
    eta_I: 0.4
    eta_o: 0.4
    eta_c: 0.15
    eta_res: 0.05
    mu_p: 400.0
    mu_R: 4.0
    mu_v: 1.0
    mu_d: 10000.0           # per m^2 finger-surface distance
    mu_F: 0.5               # per N contact force
    mu_res: 1.0
