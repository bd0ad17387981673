# Policies and their evaluation (stage evaluate; the learned policies come with train_tracking/train_residual).
kind: replay                # replay: the retarget-only baseline (open-loop retargeted joints through the PD controllers)
seeds: 10                   # rollouts per task (reset noise and friction drawn per seed)
seed: 0                     # rollout i uses seed + i
# success thresholds are the metrics contract's: score.policy
