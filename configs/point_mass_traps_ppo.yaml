# The learning test's setup (tests/test_train_learning.py): PointMass-v0 where every episode is a trap
# (a smaller cup: radius 0.55 m of circles 0.25 m, so greedy "target = goal" is stuck in ~all of them), PPO.
env: torchfabrics/PointMass-v0
algo: ppo
seed: 0
num_envs: 128
total_steps: 300000
env_kwargs:
  action_mode: target
  trap_fraction: 1.0
  cup_radius: 0.55
  circle_radius: 0.25
hyperparams:
  n_steps: 32             # x 128 envs = 4096 steps per update
  batch_size: 1024
  n_epochs: 10
  learning_rate: 1.0e-3
  gamma: 0.99
  gae_lambda: 0.95
  use_sde: true
policy_kwargs:
  net_arch: [128, 128]
  log_std_init: -2.0
eval:
  every: 0                # learning curve: the start and the end only
  episodes: 200
  final_episodes: 200
