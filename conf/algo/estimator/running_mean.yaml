# MPO: the arithmetic mean of all past estimates (eq. 20/22).
name: running_mean
