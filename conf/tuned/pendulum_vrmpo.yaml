# @package _global_
# algo=vrmpo runs Algorithm 3 here (continuous actions): its lr is algo/vrmpo_ac.yaml's, not
# Algorithm 2's, which algo/vrmpo.yaml otherwise keeps. Not tuned for this env yet.
algo:
  lr: 0.004
