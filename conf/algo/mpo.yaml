# MPO, Algorithm 1: the running mean of all past estimates (eq. 22), then the mirror step (eq. 23).
defaults:
  - mirror: lp
  - estimator: running_mean
name: mpo
form: trajectory        # discrete-action envs
lr: 0.0003
gradient: reward_to_go  # full_return (eq. 21 as written) | reward_to_go (G(PO)MDP)
big_batch: 1            # N1: one trajectory per iteration, as in Algorithm 1
batch: 1                # N2: unused with inner_steps = 0
inner_steps: 0          # m - 1
epoch_output: last
step_size: fixed        # fixed: alpha = lr (the paper) | normalised: every step has Euclidean length lr (NOT in the paper)
