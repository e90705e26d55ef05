# @package _global_
# REINFORCE on CartPole: a normalised step (NOT in the paper) of length lr; fixed steps peak and
# collapse as the gradient grows with the episode length (2-core CPU probe, 4 seeds).
algo:
  step_size: normalised
  lr: 0.03
