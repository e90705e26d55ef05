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

PyTree = object


class MirrorMap(NamedTuple):
    """psi, its gradient and the gradient of its convex conjugate psi*."""

    psi: Callable[[PyTree], jax.Array]
    grad_psi: Callable[[PyTree], PyTree]
    grad_psi_star: Callable[[PyTree], PyTree]


def _max_abs(tree: PyTree) -> jax.Array:
    return jnp.max(jnp.stack([jnp.max(jnp.abs(x)) for x in jax.tree.leaves(tree)]))


def _scaled_power_sum(tree: PyTree, p) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Returns (m, safe_m, s) with m = max|x|, s = sum (|x|/m)^p in [1, n]."""
    m = _max_abs(tree)
    safe_m = jnp.where(m > 0, m, 1.0)
    s = sum(jnp.sum((jnp.abs(x) / safe_m) ** p) for x in jax.tree.leaves(tree))
    return m, safe_m, jnp.where(m > 0, s, 1.0)


def _lp_norm(tree: PyTree, p) -> jax.Array:
    """||x||_p over all leaves, = m * s^(1/p); 0 at x = 0."""
    m, _, s = _scaled_power_sum(tree, p)
    return m * s ** (1.0 / p)


def _lp_link(tree: PyTree, p) -> PyTree:
    """The p-norm link sign(x)|x|^(p-1)/||x||_p^(p-2), the gradient of 1/2||x||_p^2.

    With u = |x|/m it equals sign(x) * u^(p-1) * m * s^((2-p)/p): every power
    is taken of a number in [0, 1] or [1, n], so nothing overflows. Maps 0 to 0.
    """
    m, safe_m, s = _scaled_power_sum(tree, p)
    scale = m * s ** ((2.0 - p) / p)
    return jax.tree.map(lambda x: jnp.sign(x) * (jnp.abs(x) / safe_m) ** (p - 1.0) * scale, tree)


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


def mirror_descent(learning_rate, mirror: MirrorMap) -> optax.GradientTransformation:
    """The mirror step of eq. 23/26/29 as an optax transformation.

    ``update(G, state, params)`` returns ``grad_psi_star(grad_psi(params) - lr*G) - params``,
    so ``optax.apply_updates`` yields the next iterate. G is the gradient of the
    loss (-J), shaped like ``params``; ``learning_rate`` may be traced.
    """

    def init(params):
        del params
        return optax.EmptyState()

    def update(updates, state, params=None):
        if params is None:
            raise ValueError("mirror_descent needs params")
        dual = jax.tree.map(lambda d, g: d - learning_rate * g, mirror.grad_psi(params), updates)
        new = mirror.grad_psi_star(dual)
        return jax.tree.map(lambda n, t: n - t, new, params), state

    return optax.GradientTransformation(init, update)
