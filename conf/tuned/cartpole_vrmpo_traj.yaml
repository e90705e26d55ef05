# @package _global_
# algo=vrmpo_traj on CartPole gets the same tuned settings as algo=vrmpo there.
defaults:
  - cartpole_vrmpo
