# Pendulum-v1 from gymnax: a cheap continuous-action task (not in the paper) for Algorithm 3 on a CPU.
name: pendulum
horizon: 200     # Gym's time limit; the env never terminates, so every episode is truncated here
gamma: 0.99
