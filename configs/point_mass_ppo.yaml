# PointMass-v0 (half the episodes are U-shaped traps), potential actions, PPO; the smoke tests train it briefly.
# Measured with nearby settings: PPO does not beat greedy here in 300 k steps (deterministic success 0.30-0.41
# vs greedy 0.50): it finds no detour around the cup, and its learned offsets cost precision at the goal,
# where |a| < 0.033 is needed. configs/point_mass_traps_ppo.yaml is the learning test's setup.
env: torchfabrics/PointMass-v0
algo: ppo
seed: 0
num_envs: 64
total_steps: 300000
env_kwargs:
  action_mode: target
hyperparams:
  n_steps: 64             # x 64 envs = 4096 steps per update
  batch_size: 1024
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  use_sde: true
policy_kwargs:
  net_arch: [128, 128]
  log_std_init: -3.0
eval:
  every: 50000
  episodes: 200
  final_episodes: 1000
