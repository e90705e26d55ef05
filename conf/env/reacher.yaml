# Reacher-v2 of the paper (Section 6.2, Table 2) as brax's reacher, simulated by MJX.
name: reacher
backend: mjx     # named explicitly: brax's classes default to generalized (env.backend=generalized to change)
horizon: 50      # Gym's Reacher-v2 time limit (the other MuJoCo tasks have 1000); episodes are truncated then, not terminated
gamma: 0.99      # D.5
