# SVRPG (Papini et al. 2018): SVRG for policy gradients; the snapshot is the epoch's big batch.
# A variance-reduced peer of VRMPO: the same loop, batches and mirror map as algo=vrmpo_traj.
defaults:
  - mirror: lp
  - estimator: svrpg
name: svrpg
form: trajectory        # discrete-action envs
lr: 0.001
gradient: reward_to_go  # full_return | reward_to_go (G(PO)MDP)
big_batch: 16           # N1: trajectories of the big batch
batch: 4                # N2: fresh trajectories per inner step
inner_steps: 4          # m - 1
epoch_output: last      # last | uniform
step_size: fixed        # fixed: alpha = lr | normalised (NOT in the paper)
