# SRVR-PG (Xu, Gao and Gu 2020): SARAH for policy gradients with importance weights.
# A variance-reduced peer of VRMPO: the same loop, batches and mirror map as algo=vrmpo_traj.
defaults:
  - mirror: lp
  - estimator: srvr_pg
name: srvr_pg
form: trajectory        # discrete-action envs
lr: 0.001
gradient: reward_to_go  # full_return | reward_to_go (G(PO)MDP)
big_batch: 16           # N1: trajectories of the big batch
batch: 4                # N2: fresh trajectories per inner step
inner_steps: 4          # m - 1
epoch_output: last      # last | uniform
step_size: fixed        # fixed: alpha = lr | normalised (NOT in the paper)
