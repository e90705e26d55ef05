# VPG: theta <- theta + lr * g(tau | theta), g with the full return R(tau) (eq. 14).
defaults:
  - mirror: euclidean
  - estimator: monte_carlo
name: vpg
form: trajectory        # discrete-action envs
lr: 0.0001
gradient: full_return   # full_return (eq. 14) | reward_to_go (G(PO)MDP)
big_batch: 1            # N1: trajectories per iteration
batch: 1                # N2: unused with inner_steps = 0
inner_steps: 0          # m - 1
epoch_output: last
step_size: fixed        # fixed: alpha = lr (the paper) | normalised: every step has Euclidean length lr (NOT in the paper)
