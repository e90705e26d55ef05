# Acrobot-v1 from gymnax (paper Section 6.1, D.1); Gym's time limit is the horizon.
name: acrobot
horizon: 500       # steps per padded episode; episodes still running here are truncated
gamma: 0.99       # D.1
policy:
  name: mlp
  hidden: [200, 100]   # D.1: two ReLU layers of 200 and 100 units, softmax output
  final_scale: 0.01    # last layer scaled so the first policy is near uniform
