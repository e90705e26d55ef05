# VRMPO. Its form follows the env's action space (algo.form=auto):
#   discrete actions   -> Algorithm 2, the trajectory form: algo=vrmpo_traj
#   continuous actions -> Algorithm 3, the actor-critic form: algo=vrmpo_ac
# Each form reads only its own keys; the CSV's form column records which one ran. lr, step_size,
# inner_steps and the mirror map are shared; tuned/<env>_vrmpo.yaml sets Algorithm 3's lr on
# continuous envs. The keys below repeat algo/vrmpo_ac.yaml (a test keeps them equal).
defaults:
  - vrmpo_traj@_here_
  - _self_
name: vrmpo
form: auto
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
