# STORM-PG (Yuan et al. 2020): recursive momentum, G_t = beta g_t + (1 - beta)(G_{t-1} + g_t - w g_{t-1}).
name: storm_pg
beta: 0.2      # the momentum weight on the fresh gradient (1: REINFORCE, 0: SRVR-PG's recursion)
