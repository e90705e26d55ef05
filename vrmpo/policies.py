"""Softmax policies over discrete actions: ``Policy(init, logits)``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp


class Policy(NamedTuple):
    init: Callable[[jax.Array], jax.Array]  # key -> params
    logits: Callable[[jax.Array, jax.Array], jax.Array]  # (params, obs [*obs_shape]) -> [num_actions]


def linear_softmax(env, init_scale: float = 0.5, init_theta: Sequence[float] | None = None) -> Policy:
    """pi_theta(a|s) proportional to exp(phi(s, a)^T theta) over ``env.features`` (Section 6.1).

    theta_0 ~ U[-init_scale, init_scale]^d (the paper uses 0.5), or the fixed
    ``init_theta``; theta has shape [d] with d the feature width.
    """
    dim = env.features(jnp.zeros(env.obs_shape)).shape[-1]
    if init_theta is not None and len(init_theta) != dim:
        raise ValueError(f"init_theta needs {dim} entries, got {len(init_theta)}")

    def init(key):
        if init_theta is not None:
            return jnp.asarray(init_theta, jnp.float32)
        return jax.random.uniform(key, (dim,), minval=-init_scale, maxval=init_scale)

    return Policy(init, lambda theta, obs: env.features(obs) @ theta)


POLICIES: dict[str, Callable[..., Policy]] = {"linear_softmax": linear_softmax}


def make(name: str, env, **options) -> Policy:
    """The registered policy ``name`` for ``env``."""
    if name not in POLICIES:
        raise KeyError(f"unknown policy {name!r}; choose from {sorted(POLICIES)}")
    return POLICIES[name](env, **options)
