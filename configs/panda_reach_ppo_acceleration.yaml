# The raw-acceleration baseline on PandaReach-v0: panda_reach_ppo's agent and budget, joint accelerations
# (qdd = 5 a rad/s^2), no fabric.
base: panda_reach_ppo
env_kwargs:
  action_mode: acceleration
