env:
  name: hopper
  backend: gymnasium
  horizon: 1000
  gamma: 0.99
algo:
  name: ppo
  form: on_policy
  lr: 0.0003
  num_envs: 1
  rollout_steps: 2500
  epoch_steps: 5000
  hidden:
  - 400
  - 300
  gae_lambda: 0.95
  value_lr: 0.001
  value_epochs: 10
  value_minibatches: 25
  normalize_observations: true
  init_log_std: 0.0
  eval_episodes: 10
  update:
    name: ppo
    clip: 0.2
    epochs: 10
    minibatches: 25
    entropy_coef: 0.0
    max_grad_norm: 0.5
seed: 0
num_seeds: 3
diagnostics: false
budget:
  trajectories: 2000
  env_steps: 200000
resume: false
checkpoint:
  chunks: 20
  every: 5
devices: null
sweep:
  p: null
  lr: null
