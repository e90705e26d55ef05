"""Short Corridor with Switched Actions (Sutton & Barto 2018, Ex. 13.1; paper Appendix B, Section 6.1).

States 0, 1, 2 (the paper's s_1, s_2, s_3) and a terminal goal 3; start in 0;
reward -1 per step. Action 0 is ``right`` and 1 is ``left``. In states 0 and 2
they move as named (left in 0 stays put); in state 1 they are reversed.

The paper's policy is a linear softmax over phi(s, right) = [1, 0] and
phi(s, left) = [0, 1], so pi(right) = sigmoid(theta_0 - theta_1) in every
state and the start value has a closed form (``start_value``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

RIGHT, LEFT = 0, 1
GOAL = 3
_NEXT = jnp.array([[1, 0], [0, 2], [GOAL, 1]], dtype=jnp.int32)  # [state, action]; row 1 reversed
OPTIMAL_P_RIGHT = 2.0 - 2.0**0.5
OPTIMAL_VALUE = -11.65685424949238  # start_value(OPTIMAL_P_RIGHT) = -(6 + 4 sqrt 2)


class State(NamedTuple):
    position: jax.Array  # [] int32 in {0, 1, 2, 3}


def start_value(p_right: jax.Array) -> jax.Array:
    """Undiscounted value of state 0 when every state picks right with probability p.

    Solves v = -1 + P v over the three non-terminal states (a 3x3 linear
    system); in closed form v_0 = (2p - 4) / (p (1 - p)), maximal at p = 2 - sqrt 2.
    """
    p = jnp.asarray(p_right, jnp.float32)
    q = 1.0 - p
    transition = jnp.array([[q, p, 0.0], [p, 0.0, q], [0.0, q, 0.0]])
    return jnp.linalg.solve(jnp.eye(3) - transition, -jnp.ones(3))[0]


def p_right(theta: jax.Array) -> jax.Array:
    """pi_theta(right | s) = sigmoid(theta_0 - theta_1) for theta of shape [2]."""
    return jax.nn.sigmoid(theta[0] - theta[1])


class ShortCorridor:
    """Pure reset/step functions; ``obs`` is the one-hot position, shape [3]."""

    num_actions = 2
    obs_shape = (3,)

    def reset(self, key: jax.Array) -> tuple[jax.Array, State]:
        del key
        state = State(jnp.zeros([], jnp.int32))
        return _obs(state), state

    def step(self, key: jax.Array, state: State, action: jax.Array):
        """Returns (obs, state, reward, terminated); the reward is -1 on every step."""
        del key
        new = State(_NEXT[state.position, action])
        return _obs(new), new, jnp.float32(-1.0), new.position == GOAL

    @staticmethod
    def features(obs: jax.Array) -> jax.Array:
        """phi(s, a) for both actions, shape [2, 2]: row right = [1, 0], row left = [0, 1]."""
        del obs
        return jnp.eye(2)

    @staticmethod
    def exact_objective(theta: jax.Array) -> jax.Array:
        """J(theta) = v(s_0) under the linear softmax policy on ``features``; differentiable."""
        return start_value(p_right(theta))


def _obs(state: State) -> jax.Array:
    return jax.nn.one_hot(jnp.minimum(state.position, 2), 3)
