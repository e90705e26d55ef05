# @package _global_
# PPO on CartPole-v1 (discrete actions): baselines' classic-control net size (64-64) and a 500-step
# batch. Reaches the 475 threshold within 20k env steps (tests/test_baselines.py checks it).
algo:
  hidden: [64, 64]
  rollout_steps: 500
  epoch_steps: 2000
  value_minibatches: 5
  update:
    minibatches: 5
