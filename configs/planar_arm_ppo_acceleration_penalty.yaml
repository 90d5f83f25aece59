# A variant of the raw-acceleration baseline: a violation costs 50 instead of 5. With the default penalty,
# ending the episode in a crash (return ~ -6) beats reaching slowly or wandering (~ -26 over 150 steps),
# and the acceleration agent learns to crash; this checks the baseline without that shortcut.
base: planar_arm_ppo_acceleration
env_kwargs:
  collision_penalty: 50.0
