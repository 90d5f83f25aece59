# PandaReach-v0 (7-dof Panda, sphere walls), potential actions (the agent moves the TCP attractor's target), PPO.
env: torchfabrics/PandaReach-v0
algo: ppo
seed: 0
num_envs: 256
total_steps: 3000000
threads: 1
checkpoint_every: 500000
env_kwargs:
  action_mode: target
hyperparams:
  n_steps: 32             # x 256 envs = 8192 steps per update
  batch_size: 2048
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  use_sde: true
policy_kwargs:
  net_arch: [128, 128]
  log_std_init: -3.0
eval:
  every: 250000
  episodes: 200
  final_episodes: 1000
