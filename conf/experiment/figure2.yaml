# @package _global_
# Figure 2 (Section 6.1, Appendix D.1): MPO with l_p mirror maps on CartPole, Acrobot and MountainCar.
# Run: vrmpo-train +experiment=figure2      (a multirun: 3 envs x 5 lr = 15 jobs)
# Each job is ONE compiled program for one (env, lr), vmapped over 5 seeds x 14 values of p.
# The same grid as an ordinary Hydra multirun, one job per (env, lr, p, seed), gives the same rows:
#   vrmpo-train +experiment=figure2 sweep.p=null num_seeds=1 \
#     algo.mirror.p=1.1,1.2,1.3,1.4,1.5,1.6,1.7,1.8,1.9,2,3,4,5 seed=0,1,2,3,4
# Deviation from the paper, stated in the results: algo.step_size=normalised (every step has
# Euclidean length lr). With the paper's fixed step, lr in {0.01..0.1} collapses every p on
# CartPole; scripts/figure2.sh also runs the fixed step with a per-p lr grid for comparison.
defaults:
  - override /algo: mpo

num_seeds: 5
budget:
  trajectories: 200      # per run, one trajectory per MPO iteration (Algorithm 1); sized for 15 min on 2 CPU cores
sweep:
  p: [1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 3.0, 4.0, 5.0]
algo:
  step_size: normalised
  gradient: reward_to_go
  big_batch: 1
env:
  gamma: 0.99            # D.1

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      env: cartpole,acrobot,mountain_car
      algo.lr: 0.01,0.02,0.04,0.08,0.1
