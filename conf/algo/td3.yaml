# TD3 (Fujimoto et al. 2018), a Table 2 baseline (paper D.5): clipped double Q, target policy
# smoothing, delayed policy updates. Defaults are sfujim/TD3's main.py/TD3.py unless noted; the nets
# are D.5's 400-300 ReLU with a tanh actor (the TD3 paper's; sfujim's code now uses 256-256).
name: td3
form: deterministic      # off-policy, deterministic actor: continuous-action envs
lr: 0.0003               # Adam step of actor and critics (sfujim: 3e-4 both); sweep.lr sweeps it
critics: 2               # clipped double Q: the min over a pair of critics (D.5)
policy_noise: 0.2        # sigma of target policy smoothing, actions in [-1, 1] (D.5; sfujim policy_noise)
noise_clip: 0.5          # c: the smoothing noise is clipped to [-c, c] (D.5; sfujim noise_clip)
policy_delay: 2          # d: actor and target updates every d critic updates (D.5; sfujim policy_freq)
tau: 0.005               # soft target update (D.5; sfujim tau)
exploration_noise: 0.1   # std of the Gaussian exploration noise in [-1, 1] units (sfujim expl_noise)
num_envs: 1              # envs stepped per iteration (sfujim: one); one update per iteration
memory: 1000000          # replay capacity (sfujim ReplayBuffer max_size)
minibatch: 256           # (sfujim batch_size)
hidden: [400, 300]       # ReLU layers of actor and critics (D.5)
start_steps: 25000       # env steps of uniform random actions first (sfujim start_timesteps)
updates: 1               # learn calls per iteration (sfujim: one per env step); raise it with num_envs
epoch_steps: 5000        # env steps between evaluations (sfujim eval_freq; D.5: 5000 iterations per epoch)
eval_episodes: 10        # deterministic episodes per evaluation (sfujim eval_policy)
