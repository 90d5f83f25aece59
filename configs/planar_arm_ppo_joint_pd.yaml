# A baseline without a fabric on PlanarArm-v0: planar_arm_ppo's agent and budget, the action joint-position
# targets (the joint_target mode's q*) tracked by a saturated, critically damped PD law
# (envs.core); a violation ends the episode with the collision penalty.
base: planar_arm_ppo
env_kwargs:
  action_mode: joint_pd
