"""Fixed-shape batches of complete episodes and the per-trajectory policy gradient g(tau | theta).

A batch holds N episodes padded to a horizon H, with ``mask`` = 1 on the real
steps. Episodes still running at H are cut there (``truncated``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

GRADIENTS = ("full_return", "reward_to_go")


class Trajectories(NamedTuple):
    obs: jax.Array  # [N, H, *obs_shape]
    actions: jax.Array  # [N, H] int32
    rewards: jax.Array  # [N, H], 0 after the episode ends
    mask: jax.Array  # [N, H] float32, 1 on real steps
    truncated: jax.Array  # [N] bool: still running at the horizon


def rollout(key, env, policy, params, num_trajectories: int, horizon: int) -> Trajectories:
    """Samples ``num_trajectories`` episodes of pi_params, each of at most ``horizon`` steps."""
    reset_key, step_key = jax.random.split(key)
    obs, state = jax.vmap(env.reset)(jax.random.split(reset_key, num_trajectories))
    alive = jnp.ones(num_trajectories, bool)

    def body(carry, key):
        obs, state, alive = carry
        action_key, env_key = jax.random.split(key)
        logits = jax.vmap(policy.logits, (None, 0))(params, obs)
        action = jax.random.categorical(action_key, logits)
        next_obs, next_state, reward, terminated = jax.vmap(env.step)(
            jax.random.split(env_key, num_trajectories), state, action)
        frozen = lambda new, old: jnp.where(alive.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)
        state = jax.tree.map(frozen, next_state, state)
        step = (obs, action, reward * alive, alive.astype(jnp.float32))
        return (frozen(next_obs, obs), state, alive & ~terminated), step

    (_, _, alive), (obs, actions, rewards, mask) = jax.lax.scan(
        body, (obs, state, alive), jax.random.split(step_key, horizon))
    swap = lambda x: jnp.swapaxes(x, 0, 1)
    return Trajectories(swap(obs), swap(actions), swap(rewards), swap(mask), alive)


def reward_to_go(rewards: jax.Array, gamma) -> jax.Array:
    """G_t = sum_{t' >= t} gamma^(t'-t) r_{t'+1}, shape [N, H] like ``rewards``."""

    def back(carry, r):
        carry = r + gamma * carry
        return carry, carry

    _, out = jax.lax.scan(back, jnp.zeros(rewards.shape[0]), rewards.T, reverse=True)
    return out.T


def step_weights(traj: Trajectories, gamma, gradient: str) -> jax.Array:
    """Weights w_t of grad log pi(a_t|s_t) in g(tau|theta) = sum_t w_t grad log pi, shape [N, H].

    ``full_return``: w_t = R(tau) = G_0, eq. 3/14/21 as the paper writes it.
    ``reward_to_go``: w_t = gamma^t G_t (G(PO)MDP), also unbiased and less noisy.
    """
    togo = reward_to_go(traj.rewards, gamma)
    if gradient == "full_return":
        weights = jnp.broadcast_to(togo[:, :1], togo.shape)
    elif gradient == "reward_to_go":
        weights = togo * gamma ** jnp.arange(togo.shape[1])
    else:
        raise KeyError(f"unknown gradient {gradient!r}; choose from {list(GRADIENTS)}")
    return weights * traj.mask


def surrogate_loss(params, policy, traj: Trajectories, weights: jax.Array) -> jax.Array:
    """-1/N sum_j sum_t w_jt log pi_params(a_jt | s_jt): its gradient is -1/N sum_j g(tau_j | params)."""
    logits = jax.vmap(jax.vmap(policy.logits, (None, 0)), (None, 0))(params, traj.obs)
    logp = jnp.take_along_axis(jax.nn.log_softmax(logits), traj.actions[..., None], -1)[..., 0]
    return -jnp.sum(logp * weights) / traj.actions.shape[0]
