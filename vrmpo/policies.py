"""Softmax policies over discrete actions: ``Policy(init, logits)``."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp


class Policy(NamedTuple):
    init: Callable[[jax.Array], object]  # key -> params pytree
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


def mlp(env, hidden: Sequence[int] = (200, 100), final_scale: float = 0.01) -> Policy:
    """A ReLU MLP with a softmax over ``env.num_actions`` (the paper's 200-100 net, D.1).

    Params are a list of (W [in, out], b [out]) pairs. Weights are LeCun-normal;
    the last layer is scaled by ``final_scale`` so the first policy is near uniform.
    """
    if not all(isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in hidden):
        raise ValueError(f"hidden must be a list of positive integers, got {list(hidden)}")
    sizes = [int(math.prod(env.obs_shape)), *hidden, env.num_actions]

    def init(key):
        keys = jax.random.split(key, len(sizes) - 1)
        layers = []
        for i, (k, n_in, n_out) in enumerate(zip(keys, sizes[:-1], sizes[1:])):
            w = jax.random.normal(k, (n_in, n_out)) / math.sqrt(n_in)
            layers.append((w * (final_scale if i == len(sizes) - 2 else 1.0), jnp.zeros(n_out)))
        return layers

    def logits(params, obs):
        x = obs.reshape(-1)
        for w, b in params[:-1]:
            x = jax.nn.relu(x @ w + b)
        w, b = params[-1]
        return x @ w + b

    return Policy(init, logits)


POLICIES: dict[str, Callable[..., Policy]] = {"linear_softmax": linear_softmax, "mlp": mlp}


def make(name: str, env, **options) -> Policy:
    """The registered policy ``name`` for ``env``."""
    if name not in POLICIES:
        raise KeyError(f"unknown policy {name!r}; choose from {sorted(POLICIES)}")
    return POLICIES[name](env, **options)
