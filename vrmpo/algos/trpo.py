"""TRPO's policy step (Schulman et al. 2015; Spinning Up's trpo and OpenAI baselines' trpo_mpi).

On the update's whole batch, with A the GAE advantages standardised over it:

1. g = grad L(theta_old) of the surrogate L(theta) = mean (pi_theta(a|s) / pi_old(a|s)) A;
2. x ~= H^{-1} g by ``cg_iters`` conjugate-gradient iterations, where H v is the
   Fisher-vector product: the jvp of grad mean KL(pi_old || pi_theta), plus
   ``damping`` * v;
3. the full step sqrt(2 max_kl / x^T H x) x, then a backtracking line search over
   ``backtrack_coeff``^j times it, j = 0..``backtrack_iters``-1: the first with
   mean KL <= max_kl and L not lower than L(theta_old), else no step.

Every loop has a fixed length and the line search evaluates all candidates and
selects one, so the step is branch-free and vmaps over seeds. TRPO has no
learning rate: ``max_kl`` sets the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from vrmpo.algos.on_policy import Batch, Head, Policy, Update


def conjugate_gradient(matvec, b: jax.Array, iters: int) -> jax.Array:
    """x ~= A^{-1} b for symmetric positive-definite A given as ``matvec``: b [n] -> x [n]."""

    def body(_, c):
        x, r, p, rr = c
        ap = matvec(p)
        alpha = rr / (p @ ap + 1e-12)
        x, r = x + alpha * p, r - alpha * ap
        rr_new = r @ r
        return x, r, r + rr_new / (rr + 1e-12) * p, rr_new

    x, *_ = jax.lax.fori_loop(0, iters, body, (jnp.zeros_like(b), b, b, b @ b))
    return x


@dataclass(frozen=True)
class Settings:
    """The algo.update.* keys of ``algo=trpo``."""

    max_kl: float
    damping: float
    cg_iters: int
    backtrack_iters: int
    backtrack_coeff: float

    def build(self, head: Head) -> Update:
        def step(policy: Policy, opt_state, batch: Batch, hp, key: jax.Array):
            del hp, key
            flat, unravel = ravel_pytree(policy)
            old_out = head.out(policy, batch.obs)
            adv = (batch.advantage - jnp.mean(batch.advantage)) / (jnp.std(batch.advantage) + 1e-8)

            def surrogate(x):
                p = unravel(x)
                return jnp.mean(jnp.exp(head.log_prob(p, head.out(p, batch.obs), batch.action) - batch.log_prob) * adv)

            def kl(x):
                p = unravel(x)
                return jnp.mean(head.kl(policy, old_out, p, head.out(p, batch.obs)))

            def fisher(v):
                return jax.jvp(jax.grad(kl), (flat,), (v,))[1] + self.damping * v

            g = jax.grad(surrogate)(flat)
            x = conjugate_gradient(fisher, g, self.cg_iters)
            full = jnp.sqrt(2.0 * self.max_kl / (x @ fisher(x) + 1e-12)) * x
            fractions = self.backtrack_coeff ** jnp.arange(self.backtrack_iters)
            candidates = flat + fractions[:, None] * full
            kls, values = jax.vmap(kl)(candidates), jax.vmap(surrogate)(candidates)
            ok = (kls <= self.max_kl) & (values >= surrogate(flat)) & jnp.all(jnp.isfinite(candidates), axis=1)
            chosen = jnp.where(jnp.any(ok), candidates[jnp.argmax(ok)], flat)
            return unravel(chosen), opt_state

        return Update(lambda policy: (), step)
