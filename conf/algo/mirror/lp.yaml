# psi(x) = 1/2 ||x||_p^2 over the whole parameter tree, p > 1 (Section 6.1; p = 2 is SGD).
name: lp
p: 2.0
