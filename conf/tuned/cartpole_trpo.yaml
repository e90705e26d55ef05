# @package _global_
# TRPO on CartPole-v1 (discrete actions): baselines' classic-control net size (64-64), 4 envs x 500
# steps per update and a cheaper value fit than Spinning Up's 80 full-batch steps (10 passes of 4
# minibatches). Reaches the maximum return, 500, within 60k env steps (tests/test_baselines.py checks it).
algo:
  hidden: [64, 64]
  num_envs: 4
  rollout_steps: 500
  epoch_steps: 4000
  value_epochs: 10
  value_minibatches: 4
