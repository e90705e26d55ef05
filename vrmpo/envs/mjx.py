"""MuJoCo tasks from brax's environments, on the backend the config names (paper Section 6.2).

brax's classes default to the ``generalized`` backend, so the env configs
name ``mjx`` explicitly. brax envs neither auto-reset nor apply a time limit:
the training loop cuts episodes at the env config's ``horizon`` (Gym's 1000
steps) and keeps that truncation apart from brax's own ``done``, which is
termination (an unhealthy hopper, a fallen pendulum).

Actions are in [-1, 1] for every task: the actuators' control ranges are
[-1, 1], except inverted_pendulum, whose brax class rescales [-1, 1] to its
[-3, 3] itself.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax import envs as brax_envs

from vrmpo.envs import BRAX_BACKENDS


class BraxEnv:
    """Pure reset/step over one brax environment: ``obs [obs_size]``, ``action [action_size]``."""

    action_high = 1.0

    def __init__(self, brax_name: str, backend: str):
        if backend not in BRAX_BACKENDS:
            raise ValueError(f"env.backend={backend!r} is unknown; choose from {', '.join(BRAX_BACKENDS)}")
        self._env = brax_envs.get_environment(brax_name, backend=backend)
        # brax's observation_size runs reset op by op (~1000 small compiles, 10-45 s on the CPU); the
        # abstract shape needs none
        self.obs_size = int(jax.eval_shape(self._env.reset, jax.random.key(0)).obs.shape[-1])
        self.action_size = int(self._env.action_size)
        self.mj_model = self._env.sys.mj_model  # what vrmpo.render draws
        self.dt = float(self._env.dt)  # seconds of simulated time per step

    @staticmethod
    def qpos(state):
        """The joint positions of a state: all a frame of the episode needs."""
        return state.pipeline_state.qpos

    def reset(self, key: jax.Array):
        state = self._env.reset(key)
        return state.obs, state

    def step(self, key: jax.Array, state, action: jax.Array):
        """Returns (obs, state, reward, terminated); brax's step is deterministic, so ``key`` is unused."""
        del key
        state = self._env.step(state, action)
        return state.obs, state, jnp.asarray(state.reward, jnp.float32), state.done > 0
