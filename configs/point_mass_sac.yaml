# PointMass-v0, potential actions, SAC (the smoke tests train it briefly; not tuned: SAC runs ~10x fewer env
# steps per second than PPO here).
env: torchfabrics/PointMass-v0
algo: sac
seed: 0
num_envs: 16
total_steps: 100000
env_kwargs:
  action_mode: target
hyperparams:
  learning_rate: 1.0e-3
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
policy_kwargs:
  net_arch: [64, 64]
eval:
  every: 25000
  episodes: 200
  final_episodes: 1000
