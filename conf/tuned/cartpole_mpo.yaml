# @package _global_
# MPO on CartPole: settings that learn (8 seeds, 2000 trajectories: mean return over the last
# 10% ~400, 2-core CPU probe). The paper's fixed step with lr in {0.01..0.1} collapses to a
# deterministic policy (return ~9), and every fixed lr tried peaks and then falls back, because
# the running mean of ALL past gradients (eq. 20) keeps pushing along early directions while the
# gradient's scale grows with the episode length. A normalised step (NOT in the paper) fixes the
# step's length at lr.
algo:
  step_size: normalised
  lr: 0.002
  big_batch: 1
