# HAPG (Shen et al. 2019; eq. 32): G_t = G_{t-1} + Hessian(theta_a) (theta_t - theta_{t-1}), batch drawn at theta_a.
name: hapg
