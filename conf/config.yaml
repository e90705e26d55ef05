# vrmpo-train: one env x one algo, trained for every member of the seeds x sweep.p x sweep.lr
# grid in ONE compiled, vmapped program. Writes <run dir>/metrics.csv.
defaults:
  - env: short_corridor
  - algo: vrmpo
  - optional tuned: ${env}_${algo}   # per (env, algo) settings that learn, e.g. tuned/cartpole_mpo.yaml
  - _self_
  - override hydra/help: vrmpo

seed: 0          # first seed; the run uses seed, seed+1, ..., seed+num_seeds-1
num_seeds: 8     # vmapped seeds
diagnostics: false  # per iteration: exact ||grad J||, the Bregman gradient mapping norm, ||G - grad J||^2 (short_corridor, random_mdp)
budget:
  trajectories: 2000   # trajectory form: sampled trajectories per run; epochs = budget // trajectories per epoch
  env_steps: 1000000   # actor-critic form (Algorithm 3): env steps per run; epochs = budget // algo.epoch_steps
resume: false    # true: skip if this exact config's result is complete under the run (or sweep) dir, else go on from its checkpoint
checkpoint:
  chunks: 20     # the run is cut into this many compiled chunks (at most one per epoch); a progress line after each
  every: 5       # save the whole training state every this many chunks (0: never); deleted once metrics.csv is written
devices: null    # split the grid across this many of the visible devices (GPUs); null: all of them
sweep:           # in-process sweeps, all in one compile; null = the single algo value
  p: null        # e.g. sweep.p=[1.5,2,3] (needs algo/mirror=lp)
  lr: null       # e.g. sweep.lr=[0.001,0.01]

hydra:
  job:
    name: vrmpo-train
    chdir: false
