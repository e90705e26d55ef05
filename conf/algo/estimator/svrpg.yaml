# SVRPG (Papini et al. 2018; eq. 31): the snapshot's big-batch gradient plus an importance-weighted correction.
name: svrpg
