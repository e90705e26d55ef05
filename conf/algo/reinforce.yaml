# REINFORCE (Williams 1992) with reward-to-go, one trajectory per update.
defaults:
  - mirror: euclidean
  - estimator: monte_carlo
name: reinforce
form: trajectory        # discrete-action envs
lr: 0.0003
gradient: reward_to_go  # full_return (eq. 14) | reward_to_go (G(PO)MDP)
big_batch: 1            # N1: trajectories per iteration
batch: 1                # N2: unused with inner_steps = 0
inner_steps: 0          # m - 1
epoch_output: last
step_size: fixed        # fixed: alpha = lr (the paper) | normalised: every step has Euclidean length lr (NOT in the paper)
