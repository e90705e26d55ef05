# VRMPO, trajectory form (Algorithm 2): a big batch opens each epoch (line 4), then m - 1
# recursive steps (eq. 25/26). algo=vrmpo is this on discrete-action envs.
defaults:
  - mirror: lp
  - estimator: recursive
name: vrmpo_traj
form: trajectory        # discrete-action envs
lr: 0.001
gradient: reward_to_go  # full_return (eq. 25 as written) | reward_to_go (G(PO)MDP)
big_batch: 16           # N1: trajectories of the big batch
batch: 4                # N2: fresh trajectories per inner step
inner_steps: 4          # m - 1 (Theorem 3 takes m - 1 = N2 ~ sqrt(N1))
epoch_output: last      # last | uniform: theta_{k,t}, t ~ U{0..m} (Algorithm 2, line 8)
step_size: fixed        # fixed: alpha = lr (the paper) | normalised: every step has Euclidean length lr (NOT in the paper)
