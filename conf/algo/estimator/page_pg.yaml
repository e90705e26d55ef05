# PAGE-PG (Gargiani et al. 2022): at each inner step a big batch with probability refresh_prob, else
# SRVR-PG's importance-weighted recursive correction on a small batch.
name: page_pg
refresh_prob: 0.2   # p: the chance of a big batch (N1 = algo.big_batch) at an inner step
