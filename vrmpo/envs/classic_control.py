"""Classic control from gymnax: CartPole-v1, Acrobot-v1 and MountainCar-v0 (paper Section 6.1, D.1),
and Pendulum-v1, a cheap continuous-action task for Algorithm 3 and the baselines.

``GymnaxEnv`` calls gymnax's ``reset_env`` / ``step_env``, which neither
auto-reset nor apply the time limit; the rollout horizon (500, 500 and 200
steps, Gym's limits; 200 for Pendulum) does the truncation, so terminated and
truncated stay apart.
Transitions are tested against gymnasium's from the same states.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


class GymnaxEnv:
    """Pure reset/step over one gymnax environment with its default parameters.

    Discrete action spaces give ``num_actions``; a box gives ``action_size``
    and the symmetric bound ``action_high`` (actions in [-high, high]).
    """

    def __init__(self, gymnax_id: str):
        import gymnax  # here, not at the top: it takes seconds to import, and only these envs need it

        self._env, self._params = gymnax.make(gymnax_id)
        space = self._env.action_space(self._params)
        self.obs_shape = tuple(self._env.observation_space(self._params).shape)
        self.obs_size = int(self.obs_shape[0])
        self.continuous = isinstance(space, gymnax.environments.spaces.Box)
        if self.continuous:
            self.action_size = int(space.shape[0]) if space.shape else 1
            self.action_high = float(space.high)
        else:
            self.num_actions = int(space.n)

    def reset(self, key: jax.Array):
        return self._env.reset_env(key, self._params)

    def step(self, key: jax.Array, state, action: jax.Array):
        """Returns (obs, state, reward, terminated); the time limit is left to the rollout."""
        obs, state, reward, terminated, _ = self._env.step_env(key, state, action, self._params)
        return obs, state, jnp.asarray(reward, jnp.float32), terminated
