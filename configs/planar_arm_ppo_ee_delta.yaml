# A baseline without a fabric on PlanarArm-v0: planar_arm_ppo's agent and budget, the action end-effector
# steps through damped least squares and the same PD law
# (envs.core); a violation ends the episode with the collision penalty.
base: planar_arm_ppo
env_kwargs:
  action_mode: ee_delta
