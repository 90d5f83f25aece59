# planar_arm_ppo on Ray RLlib: the same env, budget, PPO hyperparameters, network and gSDE exploration
# (train/rllib_algos.py maps them), sampled by env runner processes (128 / num_env_runners sub-envs each).
# More runners or nodes: --num-env-runners N --ray-address auto (see the README's Training section).
base: planar_arm_ppo
engine: rllib
rllib:
  num_env_runners: 1
