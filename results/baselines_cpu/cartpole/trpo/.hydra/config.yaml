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
  name: trpo
  form: on_policy
  num_envs: 4
  rollout_steps: 500
  epoch_steps: 4000
  hidden:
  - 64
  - 64
  gae_lambda: 0.97
  value_lr: 0.001
  value_epochs: 10
  value_minibatches: 4
  normalize_observations: true
  init_log_std: -0.5
  eval_episodes: 10
  update:
    name: trpo
    max_kl: 0.01
    damping: 0.1
    cg_iters: 10
    backtrack_iters: 10
    backtrack_coeff: 0.8
seed: 0
num_seeds: 8
budget:
  trajectories: 2000
  env_steps: 60000
sweep:
  p: null
  lr: null
