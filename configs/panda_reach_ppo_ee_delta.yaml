# A baseline without a fabric on PandaReach-v0: panda_reach_ppo's agent and budget, the action end-effector
# steps through damped least squares and the same PD law
# (envs.core); a violation ends the episode with the collision penalty.
base: panda_reach_ppo
env_kwargs:
  action_mode: ee_delta
