# @package _global_
# TD3 on Pendulum-v1: the TD3 paper's settings for small tasks (1000 random steps first, lr 1e-3,
# mini-batches of 100) and 1000-step epochs; a clear learner within 10k env steps (-1200 -> about
# -150; tests/test_baselines.py checks a smaller budget).
algo:
  lr: 0.001
  minibatch: 100
  start_steps: 1000
  epoch_steps: 1000
