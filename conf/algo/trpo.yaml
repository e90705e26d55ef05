# TRPO (Schulman et al. 2015), a Table 2 baseline (paper D.5): conjugate gradients on Fisher-vector
# products, a KL bound and a backtracking line search, branch-free so it vmaps. Defaults are Spinning
# Up's trpo unless noted; the nets are D.5's shared 400-300 ReLU (Spinning Up: 64-64 tanh).
# TRPO has no learning rate (its step is set by update.max_kl), so there is no algo.lr or sweep.lr.
name: trpo
form: on_policy          # on-policy rollouts and GAE: classic control (discrete) and MuJoCo
num_envs: 1              # envs stepped in parallel
rollout_steps: 5000      # T steps per env per update (Spinning Up: one update per 4000-step epoch)
epoch_steps: 5000        # env steps between evaluations (D.5: 5000 iterations per epoch)
hidden: [400, 300]       # ReLU layers of the policy and the value net (D.5's shared architecture)
gae_lambda: 0.97         # (Spinning Up lam)
value_lr: 0.001          # Adam step of the value net (Spinning Up vf_lr)
value_epochs: 80         # full-batch Adam steps on the value loss (Spinning Up train_v_iters)
value_minibatches: 1
normalize_observations: true   # running mean/std of observations (baselines trpo_mpi's ob_rms)
init_log_std: -0.5       # initial log std of the Gaussian policy (Spinning Up)
eval_episodes: 10        # episodes with the mean action after each epoch
update:
  name: trpo
  max_kl: 0.01           # delta, the KL bound (Spinning Up delta; baselines max_kl)
  damping: 0.1           # added to the Fisher-vector product (Spinning Up damping_coeff)
  cg_iters: 10           # conjugate-gradient iterations (Spinning Up cg_iters)
  backtrack_iters: 10    # line-search candidates (Spinning Up backtrack_iters)
  backtrack_coeff: 0.8   # step shrink per candidate (Spinning Up backtrack_coeff)
