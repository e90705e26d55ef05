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


def select_rows(mask: jax.Array, new, old):
    """Per leaf, row i of ``new`` where ``mask[i]``, else of ``old``: mask [N], leaves [N, ...]."""
    return jax.tree.map(lambda a, b: jnp.where(mask.reshape((-1,) + (1,) * (a.ndim - 1)), a, b), new, old)


def rollout(key, env, policy, params, num_trajectories: int, horizon: int) -> Trajectories:
    """Samples ``num_trajectories`` episodes of pi_params, each of at most ``horizon`` steps.

    The loop stops as soon as every episode has ended, so a batch of short
    episodes costs its longest one, not the horizon; steps past an episode's end
    stay zero with ``mask`` = 0. Step t draws from ``split(key_steps, horizon)[t]``
    whether or not the loop stops early, so samples do not depend on it.
    """
    n = num_trajectories
    reset_key, step_key = jax.random.split(key)
    obs, state = jax.vmap(env.reset)(jax.random.split(reset_key, n))
    step_keys = jax.random.split(step_key, horizon)
    buffers = Trajectories(jnp.zeros((horizon, *obs.shape), obs.dtype), jnp.zeros((horizon, n), jnp.int32),
                           jnp.zeros((horizon, n)), jnp.zeros((horizon, n)), None)

    def running(carry):
        t, _, _, alive, _ = carry
        return (t < horizon) & jnp.any(alive)

    def body(carry):
        t, obs, state, alive, out = carry
        action_key, env_key = jax.random.split(step_keys[t])
        logits = jax.vmap(policy.logits, (None, 0))(params, obs)
        action = jax.random.categorical(action_key, logits).astype(jnp.int32)
        next_obs, next_state, reward, terminated = jax.vmap(env.step)(
            jax.random.split(env_key, n), state, action)
        live = alive.astype(jnp.float32)
        out = Trajectories(out.obs.at[t].set(obs), out.actions.at[t].set(action),
                           out.rewards.at[t].set(reward * live), out.mask.at[t].set(live), None)
        return t + 1, select_rows(alive, next_obs, obs), select_rows(alive, next_state, state), alive & ~terminated, out

    _, _, _, alive, out = jax.lax.while_loop(
        running, body, (jnp.zeros([], jnp.int32), obs, state, jnp.ones(n, bool), buffers))
    swap = lambda x: jnp.swapaxes(x, 0, 1)
    return Trajectories(swap(out.obs), swap(out.actions), swap(out.rewards), swap(out.mask), alive)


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


def trajectory_log_prob(params, policy, traj: Trajectories) -> jax.Array:
    """log p(tau_j | params) up to the dynamics' terms: sum_t mask_jt log pi_params(a_jt | s_jt), shape [N]."""
    logits = jax.vmap(jax.vmap(policy.logits, (None, 0)), (None, 0))(params, traj.obs)
    logp = jnp.take_along_axis(jax.nn.log_softmax(logits), traj.actions[..., None], -1)[..., 0]
    return jnp.sum(logp * traj.mask, axis=1)


def surrogate_loss(params, policy, traj: Trajectories, weights: jax.Array) -> jax.Array:
    """-1/N sum_j sum_t w_jt log pi_params(a_jt | s_jt): its gradient is -1/N sum_j g(tau_j | params)."""
    logits = jax.vmap(jax.vmap(policy.logits, (None, 0)), (None, 0))(params, traj.obs)
    logp = jnp.take_along_axis(jax.nn.log_softmax(logits), traj.actions[..., None], -1)[..., 0]
    return -jnp.sum(logp * weights) / traj.actions.shape[0]


def policy_gradient(params, policy, traj: Trajectories, weights: jax.Array, chunk: int | None = None):
    """The gradient of ``surrogate_loss``, summed over time chunks of ``chunk`` steps.

    Only the chunks up to the longest episode of the batch are computed, so the
    padding after it costs nothing; shapes stay static for jit and vmap. The
    default chunk holds about 1024 steps of the N episodes (32 to 256 steps):
    big enough for efficient matmuls, small enough to waste little past the end.
    """
    n, horizon = traj.actions.shape
    chunk = chunk or min(256, max(32, 1024 // n))
    pad = (-horizon) % chunk
    padded = lambda x: jnp.pad(x, [(0, 0), (0, pad)] + [(0, 0)] * (x.ndim - 2))
    obs, actions, weights = padded(traj.obs), padded(traj.actions), padded(weights)
    longest = jnp.max(jnp.sum(traj.mask, axis=1)).astype(jnp.int32)

    def add_chunk(c, total):
        piece = lambda x: jax.lax.dynamic_slice_in_dim(x, c * chunk, chunk, axis=1)
        part = Trajectories(piece(obs), piece(actions), None, None, None)
        grad = jax.grad(surrogate_loss)(params, policy, part, piece(weights))
        return jax.tree.map(jnp.add, total, grad)

    zeros = jax.tree.map(jnp.zeros_like, params)
    return jax.lax.fori_loop(0, (longest + chunk - 1) // chunk, add_chunk, zeros)


def gradient_fns(policy, traj: Trajectories, weights: jax.Array, theta_s):
    """``(grad_fn, weighted_grad_fn, hvp_fn)`` of one batch sampled at ``theta_s`` (``vrmpo.estimators``).

    grad_fn(theta) = -1/N sum_j g(tau_j | theta) (``policy_gradient``);
    weighted_grad_fn(theta) = -1/N sum_j w_j(theta) g(tau_j | theta), w_j(theta) = p(tau_j|theta) / p(tau_j|theta_s),
    unbiased for -grad J(theta) (importance sampling);
    hvp_fn(v) = d/de weighted_grad_fn(theta_s + e v) at e = 0
    = -1/N sum_j [g(tau_j) <grad log p(tau_j), v> + grad g(tau_j) v] at theta_s, unbiased for
    -Hessian J(theta_s) v (Shen et al. 2019, eq. 7), by forward-over-reverse differentiation.
    """
    log_p_s = trajectory_log_prob(theta_s, policy, traj)

    def grad_fn(theta):
        return policy_gradient(theta, policy, traj, weights)

    def weighted_grad_fn(theta):
        ratio = jnp.exp(trajectory_log_prob(theta, policy, traj) - log_p_s)  # [N]
        return policy_gradient(theta, policy, traj, weights * ratio[:, None])

    def hvp_fn(v):
        return jax.jvp(weighted_grad_fn, (theta_s,), (v,))[1]

    return grad_fn, weighted_grad_fn, hvp_fn
