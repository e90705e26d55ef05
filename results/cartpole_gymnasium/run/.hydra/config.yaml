env:
  name: cartpole
  horizon: 500
  gamma: 0.99
  policy:
    name: mlp
    hidden:
    - 200
    - 100
    final_scale: 0.01
algo:
  mirror:
    name: lp
    p: 2.0
  estimator:
    name: recursive
  name: vrmpo
  form: auto
  lr: 0.03
  gradient: reward_to_go
  big_batch: 16
  batch: 4
  inner_steps: 4
  epoch_output: last
  step_size: normalised
  minibatch: 100
  hidden:
  - 400
  - 300
  memory: 1000000
  num_envs: 1
  epoch_steps: 5000
  start_steps: 10000
  updates: 1
  critic_lr: 0.001
  kappa: 0.995
  exploration_std: 0.2
  actor_loss: likelihood
  actor_actions: policy
  soft_update: target
  eval_episodes: 10
seed: 0
num_seeds: 8
diagnostics: false
budget:
  trajectories: 2000
  env_steps: 1000000
resume: false
checkpoint:
  chunks: 20
  every: 5
devices: null
sweep:
  p: null
  lr: null
