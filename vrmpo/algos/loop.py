"""The epoch loop every algorithm runs: one run, or a vmapped grid of runs cut into compiled chunks.

An algorithm supplies a ``Program``: ``start(key, hp) -> (carry, epoch_keys [K])``,
``epoch(carry, hp, key, k) -> (carry, metrics)``, where ``k`` (the epoch
index, the same for every grid member) is never vmapped, and
``summarise(metrics) -> (env_steps, finite)`` of one epoch: the env steps it
sampled, and whether the metrics that must be finite (returns, J) are.

A grid's whole training state between chunks is a ``State``: the carries
(parameters, optimiser and estimator states, replay memory, env states), the
pre-split epoch keys, and which runs have diverged. ``chunk`` advances it by a
fixed number of epochs, so a run cut into chunks, checkpointed and resumed
runs the very same compiled program on the very same inputs as one that was
never interrupted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


@dataclass(frozen=True)
class Schedule:
    """The counts of an epoch-based algorithm, whose ``Static`` is ``(Settings, Schedule)`` and whose
    ``Settings`` has ``steps_per_iteration``."""

    epochs: int
    iterations: int  # per epoch
    horizon: int  # episode length; longer episodes are truncated

    @property
    def steps_per_epoch(self) -> int:
        return self.iterations * self.steps_per_iteration


class State(NamedTuple):
    """A grid of G runs between chunks; every leaf but ``epoch`` has a leading [G] axis."""

    carry: Any  # the algorithm's carry
    epoch_keys: jax.Array  # [G, K] typed keys, one per epoch
    env_steps: jax.Array  # [G] int32: sampled so far
    diverged: jax.Array  # [G] int32: the epoch (1-based) whose learner or metrics first went non-finite; 0: none
    epoch: jax.Array  # [] int32: epochs done


def learner(carry):
    """The part of a carry that must stay finite: the learner (params, optimiser and estimator states) of
    the epoch forms' ``Carry``, or the trajectory form's whole (params, opt_state)."""
    return getattr(carry, "learner", carry)


def finite(tree) -> jax.Array:
    """[] bool: whether every float in ``tree`` is finite."""
    leaves = [x for x in jax.tree.leaves(tree) if jnp.issubdtype(x.dtype, jnp.inexact)]
    return jnp.all(jnp.stack([jnp.bool_(True), *(jnp.all(jnp.isfinite(x)) for x in leaves)]))


def _select(flag: jax.Array, a, b):
    """``a`` where ``flag`` [] else ``b``, leaf by leaf (typed PRNG keys through their data)."""

    def one(x, y):
        if jnp.issubdtype(x.dtype, jax.dtypes.prng_key):
            impl = jax.random.key_impl(x)
            return jax.random.wrap_key_data(jnp.where(flag, jax.random.key_data(x), jax.random.key_data(y)),
                                            impl=impl)
        return jnp.where(flag, x, y)

    return jax.tree.map(one, a, b)


def _flat(metrics, lead: int):
    """Each metric [*lead axes, K, per-epoch...] as [*lead axes, K * per-epoch]."""
    return jax.tree.map(lambda x: x.reshape(*x.shape[:lead], -1), metrics)


class Program(NamedTuple):
    start: Callable
    epoch: Callable
    summarise: Callable
    epochs: int  # K
    act: Callable  # (learner(carry), obs [n, ...], key) -> action [n, ...] in the env's units: the evaluated policy

    def train(self, key: jax.Array, hp) -> dict[str, jax.Array]:
        """One run: each metric [K * per-epoch] (one entry per iteration, or per epoch)."""
        carry, keys = self.start(key, hp)
        _, metrics = jax.lax.scan(lambda c, xs: self.epoch(c, hp, xs[1], xs[0]), carry,
                                  (jnp.arange(self.epochs), keys))
        return _flat(metrics, 0)

    def init(self, keys: jax.Array, hp) -> State:
        """The grid's state before its first epoch, from keys [G] and hp [G]."""
        carry, epoch_keys = jax.vmap(self.start)(keys, hp)
        zeros = jnp.zeros(len(keys), jnp.int32)
        return State(carry, epoch_keys, zeros, zeros, jnp.int32(0))

    def chunk(self, length: int, state: State, hp) -> tuple[State, dict[str, jax.Array]]:
        """``length`` more epochs of the G runs in lockstep: metrics [G, length, per-epoch...].

        Epochs past the K-th (the padding of a last, partial chunk) leave the
        state as it is and give zero metrics. A run whose learner (parameters,
        optimiser and estimator states) or summarised metrics turn non-finite
        is marked in ``diverged`` and frozen: its carry stays as before that
        epoch, and later metrics of it are meaningless.
        """

        def run(state: State, k):
            keys = jax.lax.dynamic_index_in_dim(state.epoch_keys, k, axis=1, keepdims=False)
            carry, metrics = jax.vmap(self.epoch, (0, 0, 0, None))(state.carry, hp, keys, k)
            steps, sound = jax.vmap(self.summarise)(metrics)
            stopped = state.diverged > 0
            healthy = jax.vmap(lambda c: finite(learner(c)))(carry) & sound
            carry = jax.vmap(_select)(stopped, state.carry, carry)
            diverged = jnp.where(stopped | healthy, state.diverged, k + 1)
            env_steps = state.env_steps + jnp.where(stopped, 0, steps.astype(jnp.int32))
            return State(carry, state.epoch_keys, env_steps, diverged, k + 1), metrics

        shapes = jax.eval_shape(run, state, state.epoch)[1]

        def body(state: State, k):
            return jax.lax.cond(k < self.epochs, run,
                                lambda s, k: (s, jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), shapes)),
                                state, k)

        state, metrics = jax.lax.scan(body, state, state.epoch + jnp.arange(length))
        return state, jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), metrics)

    def train_grid(self, keys: jax.Array, hp) -> dict[str, jax.Array]:
        """G runs in one chunk of all K epochs: each metric [G, K * per-epoch], equal to vmap(train) up to
        the rounding of batched kernels."""
        return _flat(self.chunk(self.epochs, self.init(keys, hp), hp)[1], 1)


def ended_mean(return_sum: jax.Array, ended: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(mean return, count) of the training episodes that ended in an epoch (NaN mean if none did), from
    per-iteration sums of their returns and counts, each [iterations]."""
    count = jnp.sum(ended)
    return jnp.where(count > 0, jnp.sum(return_sum) / jnp.maximum(count, 1), jnp.nan), count


def split_epoch_key(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """An evaluated epoch's key as (its steps' key, its evaluation's key)."""
    steps_key, eval_key = jax.random.split(key)
    return steps_key, eval_key


def epoch_program(start: Callable, epoch: Callable, schedule: Schedule, act: Callable) -> Program:
    """The ``Program`` of an evaluated epoch loop (metrics with ``eval_return_mean``, the mean of
    ``act``'s episodes with the key ``split_epoch_key(epoch key)[1]``), each metric one value per epoch."""

    def summarise(metrics):  # the training means and losses are NaN where nothing ended or learnt yet
        return jnp.int32(schedule.steps_per_epoch), jnp.isfinite(metrics["eval_return_mean"])

    return Program(start, epoch, summarise, schedule.epochs, act)
