# A random tabular MDP (5 states, 3 actions, seed 0, episodes end with probability 0.1 per step) whose
# start value J(theta) has a closed form (vrmpo/envs/random_mdp.py): exact diagnostics off the corridor.
name: random_mdp
horizon: 200      # P(an episode reaches it) = 0.9^200 ~ 7e-10: truncation is negligible
gamma: 1.0        # undiscounted, as the closed form
policy:
  name: linear_softmax
  init_scale: 0.5
  init_theta: null
