# The raw-acceleration baseline: planar_arm_ppo's agent and budget, but the action is the joint
# acceleration (qdd = 4 a rad/s^2) and no fabric protects the limits, obstacles or floor.
base: planar_arm_ppo
env_kwargs:
  action_mode: acceleration
