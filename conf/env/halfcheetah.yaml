# HalfCheetah-v2 of the paper (Section 6.2, Table 2) as brax's halfcheetah, simulated by MJX.
name: halfcheetah
backend: mjx     # named explicitly: brax's classes default to generalized (env.backend=generalized to change)
horizon: 1000    # Gym's episode length; episodes still running then are truncated (and bootstrapped), not terminated
gamma: 0.99      # D.5
