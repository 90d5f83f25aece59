# PlanarArm-v0, potential actions, SAC (off-policy; slower per env step than PPO here).
env: torchfabrics/PlanarArm-v0
algo: sac
seed: 0
num_envs: 16
total_steps: 300000
checkpoint_every: 50000
env_kwargs:
  action_mode: target
hyperparams:
  learning_rate: 1.0e-3
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 512
  gamma: 0.99
  train_freq: 1           # vector steps (16 env steps) between updates
  gradient_steps: 2
policy_kwargs:
  net_arch: [128, 128]
eval:
  every: 50000
  episodes: 200
  final_episodes: 1000
