# Short Corridor with Switched Actions (paper Appendix B, Section 6.1); optimum v* = -11.657.
name: short_corridor
horizon: 1000     # steps per padded episode; longer episodes are cut (counted as truncated)
gamma: 1.0        # the paper's v(s_1) ~ -11.6 is undiscounted
policy:
  name: linear_softmax
  init_scale: 0.5   # theta_0 ~ U[-0.5, 0.5]^2, Section 6.1
  init_theta: null  # or a fixed [theta_right, theta_left]; [-1.4722,1.4722] gives p_right = 0.05, v = -82
