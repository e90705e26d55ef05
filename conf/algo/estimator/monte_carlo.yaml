# G_t = -g(tau | theta_t) on the current batch (eq. 14): VPG, REINFORCE.
name: monte_carlo
