"""A random tabular MDP with a closed-form objective, for exact gradient diagnostics.

``num_states`` = S states, ``num_actions`` = A actions, drawn once from ``seed``:
transitions P(s' | s, a) ~ (1 - q) Dirichlet(1), rewards r(s, a) ~ U[0, 1], and at
every step the episode ends with probability q = ``termination`` (so the
undiscounted return is finite). Episodes start in state 0.

With the linear softmax policy over one-hot features phi(s, a) = e_{s A + a}
(theta of shape [S * A], pi_theta(a|s) = softmax_a theta[s A + a]), the start
value is J(theta) = e_0^T (I - P_pi)^{-1} r_pi, with P_pi(s, s') = sum_a pi(a|s) P(s'|s, a)
and r_pi(s) = sum_a pi(a|s) r(s, a) (``exact_objective``; differentiable).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class State(NamedTuple):
    position: jax.Array  # [] int32 in {0 .. S - 1}


class RandomMDP:
    """Pure reset/step functions; ``obs`` is the one-hot state, shape [S]."""

    def __init__(self, num_states: int = 5, num_actions: int = 3, termination: float = 0.1, seed: int = 0):
        self.num_states, self.num_actions, self.termination = num_states, num_actions, termination
        self.obs_shape = (num_states,)
        p_key, r_key = jax.random.split(jax.random.key(seed))
        self.transitions = (1.0 - termination) * jax.random.dirichlet(
            p_key, jnp.ones(num_states), (num_states, num_actions))  # [S, A, S'], rows sum to 1 - q
        self.rewards = jax.random.uniform(r_key, (num_states, num_actions))  # [S, A]

    def reset(self, key: jax.Array) -> tuple[jax.Array, State]:
        del key
        state = State(jnp.zeros([], jnp.int32))
        return self._obs(state), state

    def step(self, key: jax.Array, state: State, action: jax.Array):
        """Returns (obs, state, reward, terminated): the end with probability q, else s' ~ P(.|s, a)."""
        probs = self.transitions[state.position, action]
        outcome = jax.random.categorical(key, jnp.log(jnp.append(probs, self.termination)))
        new = State(jnp.minimum(outcome, self.num_states - 1).astype(jnp.int32))
        return self._obs(new), new, self.rewards[state.position, action], outcome == self.num_states

    def features(self, obs: jax.Array) -> jax.Array:
        """phi(s, a) for every action, shape [A, S * A]: row a is one-hot at s * A + a."""
        return jnp.kron(obs, jnp.eye(self.num_actions))

    def exact_objective(self, theta: jax.Array) -> jax.Array:
        """J(theta), the start value under the linear softmax policy on ``features`` (module docstring)."""
        pi = jax.nn.softmax(theta.reshape(self.num_states, self.num_actions), axis=-1)  # [S, A]
        p_pi = jnp.einsum("sa,sat->st", pi, self.transitions)
        r_pi = jnp.sum(pi * self.rewards, axis=-1)
        return jnp.linalg.solve(jnp.eye(self.num_states) - p_pi, r_pi)[0]

    def _obs(self, state: State) -> jax.Array:
        return jax.nn.one_hot(state.position, self.num_states)
