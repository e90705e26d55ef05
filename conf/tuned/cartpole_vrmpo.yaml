# @package _global_
# VRMPO on CartPole: a normalised step (NOT in the paper) of length lr, N1 = 16, N2 = 4, m - 1 = 4
# (2-core CPU probe: mean return ~370-395 after 2000 trajectories, 4 seeds).
algo:
  step_size: normalised
  lr: 0.03
