# A baseline without a fabric on PandaReach-v0: panda_reach_ppo's agent and budget, the action joint-position
# targets (the joint_target mode's q*) tracked by a saturated, critically damped PD law
# (envs.core); a violation ends the episode with the collision penalty.
base: panda_reach_ppo
env_kwargs:
  action_mode: joint_pd
