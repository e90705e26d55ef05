"""A fixed-size ring-buffer replay memory D that lives in the jitted carry (Algorithm 3, D.5)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Transitions(NamedTuple):
    """A batch of B transitions (s, a, r, s', terminated)."""

    obs: jax.Array  # [B, obs_size]
    action: jax.Array  # [B, action_size], in the env's bounds
    reward: jax.Array  # [B]
    next_obs: jax.Array  # [B, obs_size]: the true s', also when the episode ended there
    terminated: jax.Array  # [B] float32: 1 where s' is terminal (not where the time limit cut)


class Replay(NamedTuple):
    data: Transitions  # each field [capacity, ...]
    position: jax.Array  # [] int32: where the next transition goes
    size: jax.Array  # [] int32: transitions held, at most capacity


def init(capacity: int, obs_size: int, action_size: int) -> Replay:
    data = Transitions(jnp.zeros((capacity, obs_size)), jnp.zeros((capacity, action_size)),
                       jnp.zeros(capacity), jnp.zeros((capacity, obs_size)), jnp.zeros(capacity))
    zero = jnp.zeros([], jnp.int32)
    return Replay(data, zero, zero)


def add(replay: Replay, batch: Transitions) -> Replay:
    """Writes the B transitions of ``batch`` after the newest, overwriting the oldest once full."""
    capacity = replay.data.reward.shape[0]
    count = batch.reward.shape[0]
    index = (replay.position + jnp.arange(count)) % capacity
    data = jax.tree.map(lambda d, x: d.at[index].set(x.astype(d.dtype)), replay.data, batch)
    return Replay(data, (replay.position + count) % capacity, jnp.minimum(replay.size + count, capacity))


def sample(replay: Replay, key: jax.Array, batch_size: int) -> Transitions:
    """``batch_size`` transitions drawn uniformly, with replacement, from those held."""
    index = jax.random.randint(key, (batch_size,), 0, jnp.maximum(replay.size, 1))
    return jax.tree.map(lambda d: d[index], replay.data)
