"""The continuous-control networks shared by Algorithm 3 and the baselines (paper D.5).

ReLU layers of ``hidden`` units (D.5: 400 and 300, ``HIDDEN``). The actor ends in tanh, so its output
lies in [-1, 1] (scaled to the action bounds by the caller); a critic maps a
concatenated (s, a) to one value. Params are lists of (W [in, out], b [out]).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp

HIDDEN = (400, 300)


def mlp_init(key: jax.Array, sizes: Sequence[int]) -> list[tuple[jax.Array, jax.Array]]:
    """PyTorch's nn.Linear default, U(+-1/sqrt(fan_in)) for W and b, as sfujim/TD3 uses."""
    layers = []
    for k, n_in, n_out in zip(jax.random.split(key, len(sizes) - 1), sizes[:-1], sizes[1:]):
        wk, bk = jax.random.split(k)
        bound = 1.0 / math.sqrt(n_in)
        layers.append((jax.random.uniform(wk, (n_in, n_out), minval=-bound, maxval=bound),
                       jax.random.uniform(bk, (n_out,), minval=-bound, maxval=bound)))
    return layers


def mlp_apply(params, x: jax.Array) -> jax.Array:
    """ReLU between layers, linear output: x [..., in] -> [..., out]."""
    for w, b in params[:-1]:
        x = jax.nn.relu(x @ w + b)
    w, b = params[-1]
    return x @ w + b


def actor_init(key: jax.Array, obs_size: int, action_size: int, hidden: Sequence[int] = HIDDEN):
    return mlp_init(key, [obs_size, *hidden, action_size])


def actor_apply(params, obs: jax.Array) -> jax.Array:
    """The deterministic action tanh(mlp(s)) in [-1, 1]: obs [..., obs_size] -> [..., action_size]."""
    return jnp.tanh(mlp_apply(params, obs))


def critic_init(key: jax.Array, obs_size: int, action_size: int, num: int = 2, hidden: Sequence[int] = HIDDEN):
    """``num`` independent critics (2: the pair of double Q), their params stacked on a leading axis."""
    return jax.vmap(lambda k: mlp_init(k, [obs_size + action_size, *hidden, 1]))(jax.random.split(key, num))


def critic_apply(params, obs: jax.Array, action: jax.Array) -> jax.Array:
    """Q_j(s, a) of every stacked critic: obs [..., obs], action [..., act] -> [num, ...]."""
    x = jnp.concatenate([obs, action], axis=-1)
    return jax.vmap(lambda p: mlp_apply(p, x)[..., 0])(params)
