# VRMPO, actor-critic form (Algorithm 3, D.2): off-policy, a replay memory, two critics, and
# recursive l_p mirror steps for the actor. algo=vrmpo is this on continuous-action envs.
# The choices the paper leaves open are explained in vrmpo/algos/vrmpo_ac.py.
defaults:
  - mirror: lp
name: vrmpo_ac
form: actor_critic      # continuous-action envs
lr: 0.004               # alpha of the actor's mirror step (eq. 73), from D.5's grid {0.1, 0.01, 0.004, 0.008}
step_size: fixed        # fixed: alpha = lr (the paper) | normalised: every step has Euclidean length lr (NOT in the paper)
inner_steps: 4          # m - 1: recursive actor steps after G_{k,0}, and critic steps, per iteration (not in the paper)
minibatch: 100          # N (D.5)
hidden: [400, 300]       # ReLU layers of actor and critics (D.5)
memory: 1000000         # |D| (D.5)
num_envs: 1             # envs stepped per iteration, vmapped (1 in the paper)
epoch_steps: 5000       # env steps per epoch (D.5: 5000 iterations per epoch); evaluation after each
start_steps: 10000      # env steps of uniform random actions before learning (sfujim/TD3 uses 25000)
updates: 1              # learn calls (each m-1 critic and m actor steps) per iteration (1 in the paper)
critic_lr: 0.001        # Adam step of both critics (eq. 75 minimises by gradient steps)
kappa: 0.995            # soft update (Algorithm 3's last lines); 1 - kappa is TD3's tau = 0.005
exploration_std: 0.2    # sigma of pi(a|s) = N(tanh f(s), sigma^2), actions in [-1, 1] before scaling
actor_loss: likelihood  # likelihood: -log pi(a|s) * normalised advantage of min_j Q_j | literal: * min_j Q_j | reparam
actor_actions: policy   # policy: a ~ pi_theta at replay states | replay: the stored actions (the box as written)
soft_update: target     # target: soft-updated target networks | online: the online params become the average
eval_episodes: 10       # deterministic episodes after each epoch
