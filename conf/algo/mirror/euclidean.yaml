# psi(x) = 1/2 ||x||_2^2: the mirror step is plain gradient descent.
name: euclidean
