"""Mirror maps and the mirror-descent step of mirror policy optimization (MPO).

A mirror map is ``MirrorMap(psi, grad_psi, grad_psi_star)`` acting on a whole
parameter pytree. The l_p map is psi(x) = 1/2 ||x||_p^2 with ONE norm taken over
every leaf; its link functions are the p-norm links of Gentile (2003), quoted in
Section 6.1 of the paper::

    grad_psi(x)_j      = sign(x_j) |x_j|^(p-1) / ||x||_p^(p-2)
    grad_psi_star(y)_j = sign(y_j) |y_j|^(q-1) / ||y||_q^(q-2),   1/p + 1/q = 1

The literal formula overflows or underflows outside about p in (1.1, 10), so
both are evaluated after dividing by the largest |x_j| (``_lp_link``). What
remains is float32's own range: an entry of grad_psi(x) below ~1e-38 flushes to
zero, which for p = 10 happens for entries under ~1e-4 of the largest once
||x|| is below ~1e-10.

``mirror_descent`` is the step of eq. 23/26/29 as an optax transformation,
theta' = grad_psi_star(grad_psi(theta) - lr * G), where G is the gradient of
the loss -J (Beck & Teboulle 2003).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax.flatten_util import ravel_pytree

PyTree = object


class MirrorMap(NamedTuple):
    """psi, its gradient and the gradient of its convex conjugate psi*."""

    psi: Callable[[PyTree], jax.Array]
    grad_psi: Callable[[PyTree], PyTree]
    grad_psi_star: Callable[[PyTree], PyTree]


def _max_abs(tree: PyTree) -> jax.Array:
    return jnp.max(jnp.stack([jnp.max(jnp.abs(x)) for x in jax.tree.leaves(tree)]))


def _scaled_powers(tree: PyTree, p) -> tuple[jax.Array, jax.Array, PyTree]:
    """Returns (m, s, log_u): m = max|x|, log_u = log(|x|/m) per leaf, s = sum (|x|/m)^p in [1, n].

    Powers of u = |x|/m are exp(k * log_u), one log shared by every power taken
    (XLA's pow costs a log and an exp each time); exp(-inf) = 0 covers u = 0.
    """
    m = _max_abs(tree)
    safe_m = jnp.where(m > 0, m, 1.0)
    log_u = jax.tree.map(lambda x: jnp.log(jnp.abs(x) / safe_m), tree)
    s = sum(jnp.sum(jnp.exp(p * lu)) for lu in jax.tree.leaves(log_u))
    return m, jnp.where(m > 0, s, 1.0), log_u


def _lp_norm(tree: PyTree, p) -> jax.Array:
    """||x||_p over all leaves, = m * s^(1/p); 0 at x = 0."""
    m, s, _ = _scaled_powers(tree, p)
    return m * s ** (1.0 / p)


def _lp_link(tree: PyTree, p) -> PyTree:
    """The p-norm link sign(x)|x|^(p-1)/||x||_p^(p-2), the gradient of 1/2||x||_p^2.

    With u = |x|/m it equals sign(x) * u^(p-1) * m * s^((2-p)/p): every power
    is taken of a number in [0, 1] or [1, n], so nothing overflows. Maps 0 to 0.
    """
    m, s, log_u = _scaled_powers(tree, p)
    scale = m * s ** ((2.0 - p) / p)
    return jax.tree.map(lambda x, lu: jnp.sign(x) * jnp.exp((p - 1.0) * lu) * scale, tree, log_u)


def lp(p) -> MirrorMap:
    """The l_p mirror map psi(x) = 1/2 ||x||_p^2, p > 1 (Section 6.1).

    ``p`` may be a traced scalar, so one compiled program can vmap over p.
    The conjugate exponent is q = p / (p - 1).
    """
    q = p / (p - 1.0)
    return MirrorMap(
        psi=lambda x: 0.5 * _lp_norm(x, p) ** 2,
        grad_psi=lambda x: _lp_link(x, p),
        grad_psi_star=lambda y: _lp_link(y, q),
    )


def euclidean() -> MirrorMap:
    """psi(x) = 1/2 ||x||_2^2: both links are the identity and the step is SGD."""
    return MirrorMap(
        psi=lambda x: 0.5 * sum(jnp.sum(v**2) for v in jax.tree.leaves(x)),
        grad_psi=lambda x: x,
        grad_psi_star=lambda y: y,
    )


MIRRORS: dict[str, Callable[..., MirrorMap]] = {"lp": lp, "euclidean": euclidean}


def make(name: str, p=None) -> MirrorMap:
    """The registered mirror map ``name``; ``p`` is used by ``lp`` only."""
    if name not in MIRRORS:
        raise KeyError(f"unknown mirror {name!r}; choose from {sorted(MIRRORS)}")
    return lp(p) if name == "lp" else MIRRORS[name]()


STEP_SIZES = ("fixed", "normalised")
_SECANT_ITERATIONS = 8


def _euclidean_norm(tree: PyTree) -> jax.Array:
    return jnp.sqrt(sum(jnp.sum(x**2) for x in jax.tree.leaves(tree)))


def _normalised_alpha(learning_rate, grad: PyTree, length: Callable[[jax.Array], jax.Array]) -> jax.Array:
    """alpha with length(alpha) = learning_rate, by secant steps on log length against log alpha.

    length(alpha), the step's Euclidean norm, is close to c * alpha^r (r = 1 for
    p = 2, where the first guess lr / ||G||_2 is exact). Returns 0 for G = 0.
    """
    grad_norm = _euclidean_norm(grad)
    safe = lambda x: jnp.where(x > 0, x, 1.0)
    alpha = learning_rate / safe(grad_norm)
    size = length(alpha)

    def secant(_, carry):
        alpha, size, slope = carry
        new = alpha * (learning_rate / safe(size)) ** (1.0 / slope)
        new_size = length(new)
        moved = jnp.abs(jnp.log(new / alpha)) > 1e-6
        slope = jnp.where(moved, jnp.log(safe(new_size) / safe(size)) / jnp.where(moved, jnp.log(new / alpha), 1.0),
                          slope)
        return new, new_size, jnp.clip(slope, 0.1, 4.0)

    alpha, _, _ = jax.lax.fori_loop(0, _SECANT_ITERATIONS, secant, (alpha, size, jnp.ones_like(alpha)))
    return jnp.where(grad_norm > 0, alpha, 0.0)


def mirror_descent(learning_rate, mirror: MirrorMap, step_size: str = "fixed") -> optax.GradientTransformation:
    """The mirror step of eq. 23/26/29 as an optax transformation.

    ``update(G, state, params)`` returns ``grad_psi_star(grad_psi(params) - alpha*G) - params``,
    so ``optax.apply_updates`` yields the next iterate. G is the gradient of the
    loss (-J), shaped like ``params``; ``learning_rate`` may be traced.

    ``step_size="fixed"``: alpha = learning_rate, as in the paper.
    ``step_size="normalised"`` (NOT in the paper): alpha_k is chosen so that the
    step's Euclidean length is ``learning_rate``, whatever p and the scale of G;
    for p = 2 this is normalised gradient descent. alpha_k solves
    ||step(alpha)||_2 = lr by a few secant steps (``_normalised_alpha``); the
    step is still an exact mirror step, only its alpha adapts.
    """
    if step_size not in STEP_SIZES:
        raise KeyError(f"unknown step size {step_size!r}; choose from {list(STEP_SIZES)}")

    def init(params):
        del params
        return optax.EmptyState()

    def update(updates, state, params=None):
        if params is None:
            raise ValueError("mirror_descent needs params")
        # One flat vector: a few fused kernels per link instead of a few per leaf.
        theta, unravel = ravel_pytree(params)
        grad, _ = ravel_pytree(updates)
        dual = mirror.grad_psi(theta)
        step = lambda alpha: mirror.grad_psi_star(dual - alpha * grad) - theta
        alpha = learning_rate
        if step_size == "normalised":
            alpha = _normalised_alpha(learning_rate, grad, lambda a: _euclidean_norm(step(a)))
        return unravel(step(alpha)), state

    return optax.GradientTransformation(init, update)
