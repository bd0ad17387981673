# @package _global_
# A GPU machine (`+hardware=gpu`, with any conf/experiment row): ManiSkill's batched physx_cuda envs in one
# process and the learner on cuda. Scaled in ManipTrans' direction (4096 envs, tens of millions of steps on an
# RTX 4090); the defaults in conf/ fit a 2-core CPU. The development machines have no GPU: this preset composes
# and is checked at start (a machine without CUDA gets one line saying so), but it has not been run.
robot:
  env:
    sim_backend: physx_cuda
policy:
  ppo:
    num_envs: 1024          # envs in one physx_cuda scene
    total_steps: 20000000   # control steps summed over the envs, per stage
    rollout_steps: 32
    minibatches: 8          # 1024 x 32 / 8 = 4096 samples per minibatch
    torch_threads: 4
    device: cuda
