# PlanarArm-v0 with trap walls, potential actions (the agent moves the fabric attractor's target), PPO.
# The default config: `make demo` trains it (seed 0) and evaluates it against the greedy policy.
env: torchfabrics/PlanarArm-v0
algo: ppo
seed: 0
num_envs: 128
total_steps: 1500000
threads: 1
checkpoint_every: 250000
env_kwargs:
  action_mode: target
hyperparams:
  n_steps: 64             # x 128 envs = 8192 steps per update
  batch_size: 2048
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  use_sde: true           # state-dependent exploration, fixed over a rollout: consistent detours
policy_kwargs:
  net_arch: [128, 128]
  log_std_init: -3.0      # small noise around the greedy action a = 0 (independent noise of std 0.14-0.37 failed)
eval:
  every: 150000
  episodes: 200
  final_episodes: 1000
