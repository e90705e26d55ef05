"""Gymnasium's MuJoCo v5 tasks (``env.backend=gymnasium``), stepped by native MuJoCo on the host from
inside the jitted loops.

The envs live in this process as ``gymnasium.make`` instances. Jitted code reaches them through
``jax.experimental.io_callback`` (ordered, so calls run in program order, once each), wrapped in a
``custom_vmap`` rule: the vmaps over the grid's G members and the E envs of each fold into ONE host call
per step, which steps all G x E envs in turn. The JAX-side env state is each env's slot (its index in
the host pool, int32); the MuJoCo state stays on the host, so a checkpoint cannot hold it.

Two pools: the training envs, which auto-reset on the host (Gymnasium's ``terminated`` and
``truncated`` kept apart: the time limit, ``max_episode_steps = env.horizon``, is truncation), and the
evaluation envs, reset for every evaluation and held once their episode ends. Every reset is seeded
from the JAX key of that env (``reset(seed=...)``), so a run is deterministic; an auto-reset draws
from the env's own generator, seeded at the first reset.
"""

from __future__ import annotations

import contextlib
import io

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import io_callback

IDS = {"hopper": "Hopper-v5", "walker2d": "Walker2d-v5", "halfcheetah": "HalfCheetah-v5", "reacher": "Reacher-v5",
       "inverted_pendulum": "InvertedPendulum-v5", "inverted_double_pendulum": "InvertedDoublePendulum-v5"}


def make(env_id: str, horizon: int) -> gymnasium.Env:
    """``gymnasium.make(env_id)`` with its time limit at ``horizon``, MuJoCo's model-compiler notes kept quiet."""
    with contextlib.redirect_stderr(io.StringIO()):
        return gymnasium.make(env_id, max_episode_steps=horizon)


def reset_seed(key_data: np.ndarray) -> int:
    """A reset seed from a key's two uint32 words."""
    return int(key_data[0]) << 32 | int(key_data[1])


class _Pool:
    """Host envs of one role; every array argument has any leading batch shape [...]."""

    def __init__(self, env_id: str, horizon: int, autoreset: bool):
        self.env_id, self.horizon, self.autoreset = env_id, horizon, autoreset
        self.envs: list[gymnasium.Env] = []
        self.ended = np.zeros(0, bool)

    def reset(self, key_data: np.ndarray):
        """key_data [..., 2] uint32 -> (obs [..., O] float32, slots [...] int32): one env per key, seeded by it."""
        keys = np.asarray(key_data).reshape(-1, 2)
        while len(self.envs) < len(keys):
            self.envs.append(make(self.env_id, self.horizon))
        obs = np.stack([self.envs[i].reset(seed=reset_seed(k))[0] for i, k in enumerate(keys)])
        self.ended = np.zeros(len(keys), bool)
        shape = key_data.shape[:-1]
        return obs.reshape(*shape, -1).astype(np.float32), np.arange(len(keys), dtype=np.int32).reshape(shape)

    def step(self, slots: np.ndarray, action: np.ndarray):
        """slots [...], action [..., A] -> (next_obs, obs, reward, terminated, truncated): next_obs [..., O] is
        the true s'; obs is the reset observation where the episode ended (training pool) or s' (evaluation
        pool, whose ended envs are held: not stepped, reward 0, flags set)."""
        shape, n = slots.shape, slots.size
        flat, acts = np.asarray(slots).reshape(n), np.asarray(action, np.float64).reshape(n, -1)
        size = self.envs[0].observation_space.shape[0]
        next_obs, obs = np.zeros((n, size), np.float32), np.zeros((n, size), np.float32)
        reward, terminated, truncated = np.zeros(n, np.float32), np.zeros(n, bool), np.zeros(n, bool)
        for j, (i, a) in enumerate(zip(flat, acts)):
            env = self.envs[i]
            if self.ended[i]:
                terminated[j] = truncated[j] = True
                continue
            o, reward[j], terminated[j], truncated[j], _ = env.step(a)
            next_obs[j] = obs[j] = o
            if terminated[j] or truncated[j]:
                if self.autoreset:
                    obs[j] = env.reset()[0]
                else:
                    self.ended[i] = True
        return (next_obs.reshape(*shape, size), obs.reshape(*shape, size), reward.reshape(shape),
                terminated.reshape(shape), truncated.reshape(shape))


def _host_call(fn, result):
    """``fn`` on the host, once per call of the returned function however it is vmapped: ``result(*args)`` gives
    the output's ShapeDtypeStructs for inputs of any leading batch shape."""

    @jax.custom_batching.custom_vmap
    def call(*args):
        return io_callback(fn, result(*args), *args, ordered=True)

    @call.def_vmap
    def _batched(axis_size, in_batched, *args):
        args = [a if b else jnp.broadcast_to(a, (axis_size, *a.shape)) for a, b in zip(args, in_batched)]
        out = call(*args)
        return out, jax.tree.map(lambda _: True, out)

    return call


class GymnasiumEnv:
    """One Gymnasium MuJoCo v5 task behind the loops' env interface: ``obs [obs_size]``, ``action [action_size]``
    in [-action_high, action_high]; ``on_host`` tells ``vrmpo.episodes`` to use the host's auto-reset."""

    on_host = True

    def __init__(self, name: str, horizon: int):
        self.env_id = IDS[name]
        probe = make(self.env_id, horizon)
        self.obs_size = int(probe.observation_space.shape[0])
        self.action_size = int(probe.action_space.shape[0])
        self.action_high = float(probe.action_space.high[0])
        probe.close()
        self._pools = {role: _Pool(self.env_id, horizon, autoreset=role == "train") for role in ("train", "eval")}
        obs = lambda *lead: jax.ShapeDtypeStruct((*lead, self.obs_size), jnp.float32)
        flag = lambda lead: jax.ShapeDtypeStruct(lead, jnp.bool_)
        self._reset = {role: _host_call(pool.reset, lambda k: (obs(*k.shape[:-1]),
                                                               jax.ShapeDtypeStruct(k.shape[:-1], jnp.int32)))
                       for role, pool in self._pools.items()}
        self._step = {role: _host_call(pool.step, lambda s, a: (obs(*s.shape), obs(*s.shape),
                                                                jax.ShapeDtypeStruct(s.shape, jnp.float32),
                                                                flag(s.shape), flag(s.shape)))
                      for role, pool in self._pools.items()}

    def host_reset(self, key: jax.Array, role: str):
        """A typed key [] -> (obs [obs_size], slot []): a fresh episode of a ``role`` env (train or eval)."""
        return self._reset[role](jax.random.key_data(key))

    def host_step(self, slot: jax.Array, action: jax.Array, role: str):
        """slot [], action [action_size] -> (next_obs, obs, reward, terminated, truncated) of ``_Pool.step``."""
        return self._step[role](slot, action.astype(jnp.float32))
