# VRMPO: G_{k,t} = G_{k,t-1} + g(theta_t) - g(theta_{t-1}) on shared trajectories (eq. 25/28).
name: recursive
