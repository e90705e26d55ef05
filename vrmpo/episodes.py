"""Stepping E envs with episode bookkeeping and auto-reset, and deterministic evaluation episodes.

Shared by every epoch-based loop (Algorithm 3, TD3/DDPG, PPO/TRPO). An episode
ends when the env terminates or reaches ``horizon`` steps; only termination
counts as terminal, so time-limit truncation can bootstrap. Envs stepped on the
host (``on_host``: ``vrmpo.envs.gymnasium_mujoco``) reset themselves and apply
the time limit there, and evaluate in a fixed-length scan: a host call cannot
sit in a while loop that the grid's vmap batches.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from vrmpo.rollout import select_rows


class Envs(NamedTuple):
    obs: jax.Array  # [E, *obs_shape]
    state: object  # [E, ...]
    episode_return: jax.Array  # [E]
    episode_length: jax.Array  # [E] int32


class Step(NamedTuple):
    envs: Envs  # after the step, reset where an episode ended
    next_obs: jax.Array  # [E, *obs_shape]: the true s', before any reset
    reward: jax.Array  # [E]
    terminated: jax.Array  # [E] bool
    done: jax.Array  # [E] bool: terminated or truncated at the horizon
    ended_return: jax.Array  # [] sum of the returns of the episodes that ended
    ended: jax.Array  # [] how many ended


def reset(env, key: jax.Array, num_envs: int) -> Envs:
    if getattr(env, "on_host", False):
        obs, state = jax.vmap(lambda k: env.host_reset(k, "train"))(jax.random.split(key, num_envs))
    else:
        obs, state = jax.vmap(env.reset)(jax.random.split(key, num_envs))
    zeros = jnp.zeros(num_envs)
    return Envs(obs, state, zeros, zeros.astype(jnp.int32))


def step(env, horizon: int, envs: Envs, action: jax.Array, key: jax.Array) -> Step:
    """One step of every env with ``action`` [E, ...] (in the env's own units), then auto-reset."""
    if getattr(env, "on_host", False):
        return _host_step(env, envs, action)
    e = envs.obs.shape[0]
    env_key, reset_key = jax.random.split(key)
    next_obs, state, reward, terminated = jax.vmap(env.step)(jax.random.split(env_key, e), envs.state, action)
    episode_return = envs.episode_return + reward
    episode_length = envs.episode_length + 1
    done = terminated | (episode_length >= horizon)
    fresh = reset(env, reset_key, e)
    after = Envs(select_rows(done, fresh.obs, next_obs), select_rows(done, fresh.state, state),
                 jnp.where(done, 0.0, episode_return), jnp.where(done, 0, episode_length))
    return Step(after, next_obs, reward, terminated, done, jnp.sum(jnp.where(done, episode_return, 0.0)),
                jnp.sum(done))


def _host_step(env, envs: Envs, action: jax.Array) -> Step:
    next_obs, obs, reward, terminated, truncated = jax.vmap(lambda s, a: env.host_step(s, a, "train"))(
        envs.state, action)
    episode_return = envs.episode_return + reward
    done = terminated | truncated
    after = Envs(obs, envs.state, jnp.where(done, 0.0, episode_return), jnp.where(done, 0, envs.episode_length + 1))
    return Step(after, next_obs, reward, terminated, done, jnp.sum(jnp.where(done, episode_return, 0.0)),
                jnp.sum(done))


def evaluate(env, act: Callable[[jax.Array, jax.Array], jax.Array], key: jax.Array, episodes: int, horizon: int):
    """Returns [n] and lengths [n] of ``episodes`` = n fresh episodes of ``act(obs [n, ...], key) -> action
    [n, ...]`` (the key is fresh at every step; deterministic policies ignore it).

    The loop stops once every episode has ended (or at ``horizon``).
    """
    if getattr(env, "on_host", False):
        return _host_evaluate(env, act, key, episodes, horizon)
    obs, state = jax.vmap(env.reset)(jax.random.split(key, episodes))

    def running(c):
        return (c[0] < horizon) & jnp.any(c[3])

    def body(c):
        t, obs, state, alive, ret, length = c
        obs, state, alive, reward = _advance(env, act, key, t, obs, state, alive)
        return t + 1, obs, state, alive, ret + reward, length + c[3]

    zeros = jnp.zeros(episodes)
    c = jax.lax.while_loop(running, body, (jnp.zeros([], jnp.int32), obs, state, jnp.ones(episodes, bool),
                                           zeros, zeros))
    return c[4], c[5]


def record(env, act, key: jax.Array, episodes: int, horizon: int, view: Callable):
    """The episodes of ``evaluate`` (the same keys, so the same episodes) as ``view(state)`` at every step:
    (views [horizon + 1, n, ...] from the reset on, alive [horizon + 1, n] bool, returns [n]). Not for
    envs on the host."""
    obs, state = jax.vmap(env.reset)(jax.random.split(key, episodes))

    def body(c, t):
        obs, state, alive, ret = c
        obs, state, alive_next, reward = _advance(env, act, key, t, obs, state, alive)
        return (obs, state, alive_next, ret + reward), (jax.vmap(view)(state), alive_next)

    first = (jax.vmap(view)(state), jnp.ones(episodes, bool))
    (_, _, _, ret), (views, alive) = jax.lax.scan(body, (obs, state, first[1], jnp.zeros(episodes)),
                                                  jnp.arange(horizon))
    join = lambda a, b: jnp.concatenate([a[None], b])
    return jax.tree.map(join, first[0], views), join(first[1], alive), ret


def _advance(env, act, key, t, obs, state, alive):
    """Step ``t`` of the evaluation episodes: the live ones step, the ended ones are held. Returns (obs, state,
    alive, reward [n], 0 where held)."""
    n = obs.shape[0]
    step_key = jax.random.fold_in(key, t)
    next_obs, state_new, reward, terminated = jax.vmap(env.step)(
        jax.random.split(step_key, n), state, act(obs, jax.random.fold_in(step_key, 1)))
    return (select_rows(alive, next_obs, obs), select_rows(alive, state_new, state), alive & ~terminated,
            reward * alive)


def _host_evaluate(env, act, key: jax.Array, episodes: int, horizon: int):
    obs, slots = jax.vmap(lambda k: env.host_reset(k, "eval"))(jax.random.split(key, episodes))

    def body(c, t):
        obs, alive, ret, length = c
        next_obs, _, reward, terminated, truncated = jax.vmap(lambda s, a: env.host_step(s, a, "eval"))(
            slots, act(obs, jax.random.fold_in(key, t)))
        return (next_obs, alive & ~(terminated | truncated), ret + reward * alive, length + alive), None

    zeros = jnp.zeros(episodes)
    (_, _, ret, length), _ = jax.lax.scan(body, (obs, jnp.ones(episodes, bool), zeros, zeros), jnp.arange(horizon))
    return ret, length
