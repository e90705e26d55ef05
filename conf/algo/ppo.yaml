# PPO with the clipped objective and GAE (Schulman et al. 2017), a Table 2 baseline (paper D.5).
# Defaults are OpenAI baselines' ppo2 for MuJoCo unless noted; the nets are D.5's shared 400-300 ReLU
# (baselines: 64-64 tanh). See vrmpo/algos/on_policy.py and ppo.py.
name: ppo
form: on_policy          # on-policy rollouts and GAE: classic control (discrete) and MuJoCo
lr: 0.0003               # Adam step of the policy (baselines ppo2 mujoco: 3e-4); sweep.lr sweeps it
num_envs: 1              # envs stepped in parallel (baselines mujoco: 1)
rollout_steps: 2500      # T steps per env per update (baselines nsteps 2048; 2500 makes 2 updates per epoch)
epoch_steps: 5000        # env steps between evaluations (D.5: 5000 iterations per epoch)
hidden: [400, 300]       # ReLU layers of the policy and the value net (D.5's shared architecture)
gae_lambda: 0.95         # (baselines lam)
value_lr: 0.001          # Adam step of the value net, fitted apart from the policy (Spinning Up vf_lr)
value_epochs: 10         # passes over the batch for the value fit (as the policy's noptepochs)
value_minibatches: 25    # minibatches per pass (minibatch 100; baselines: 32 of 64)
normalize_observations: true   # running mean/std of observations (baselines' VecNormalize)
init_log_std: 0.0        # initial log std of the Gaussian policy (baselines)
eval_episodes: 10        # episodes with the mean action after each epoch
update:
  name: ppo
  clip: 0.2              # epsilon of the clipped ratio (baselines cliprange)
  epochs: 10             # passes over the batch (baselines noptepochs)
  minibatches: 25        # minibatches per pass, 100 samples each (baselines nminibatches 32 of 64)
  entropy_coef: 0.0      # (baselines ent_coef for MuJoCo)
  max_grad_norm: 0.5     # global gradient-norm clip (baselines max_grad_norm)
