# Policies, their training (train_tracking) and their evaluation (evaluate).
kind: replay                # replay: the retarget-only baseline (open-loop retargeted joints through the PD
                            # controllers); tracking: stage I, pi_I from train_tracking; residual: stage I + the
                            # stage II residual from train_residual
seeds: 10                   # evaluation rollouts per task (reset noise and friction drawn per seed)
seed: 0                     # rollout i uses seed + i; also the training seed
video: none                 # none | cpu | gpu: evaluate also writes evaluate/rollout.mp4 of the first rollout,
                            # rendered with this SAPIEN backend (cpu: Mesa's lavapipe, scripts/setup_system.sh)
tracking:                   # stage I: bounded corrections u in [-1,1] around the retargeted joint targets
  bounds:
    root_position: 0.02     # metres, the floating base's x/y/z
    root_rotation: 0.15     # radians, the floating base's rotations
    joints: 0.25            # radians, the wrist and the driven finger joints
  random_start: true        # reference-state initialization at random phases of the clip while training
residual:                   # stage II: bounded residuals v in [-1,1] on top of the frozen pi_I
  bounds:
    root_position: 0.015
    root_rotation: 0.1
    joints: 0.3
  random_start: true
ppo:                        # egoaero/policy/ppo.py, both stages; steps are control steps summed over the envs
  num_envs: 8               # physx_cpu: one env process each; on 2 cores 1/2/4/8 processes gave 237/364/325-373/520
                            # steps/s (more processes hide the pipe round trips); ~0.6 GB each
  total_steps: 120000
  rollout_steps: 50         # per env and iteration (short horizons; every iteration starts from seeded resets)
  epochs: 5
  minibatches: 4
  learning_rate: 0.0003
  gamma: 0.95
  gae_lambda: 0.95
  clip_coef: 0.2
  value_coef: 0.5
  entropy_coef: 0.0
  max_grad_norm: 0.5
  target_kl: 0.05           # stop an iteration's epochs beyond this approximate KL (0: never)
  hidden: [256, 256]
  init_log_std: -1.0        # exploration std e^-1 of each correction bound at the start
  checkpoint_every: 5       # iterations between resumable checkpoints
  torch_threads: 1          # learner threads (the env processes take the cores)
  device: cpu               # the learner's torch device (cuda with robot.env.sim_backend=physx_cuda)
# success thresholds are the metrics contract's: score.policy
