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
  name: ppo
  form: on_policy
  lr: 0.0003
  num_envs: 1
  rollout_steps: 500
  epoch_steps: 2000
  hidden:
  - 64
  - 64
  gae_lambda: 0.95
  value_lr: 0.001
  value_epochs: 10
  value_minibatches: 5
  normalize_observations: true
  init_log_std: 0.0
  eval_episodes: 10
  update:
    name: ppo
    clip: 0.2
    epochs: 10
    minibatches: 5
    entropy_coef: 0.0
    max_grad_norm: 0.5
seed: 0
num_seeds: 8
budget:
  trajectories: 2000
  env_steps: 20000
sweep:
  p: null
  lr: null
