"""The epoch loop every algorithm runs: one run, or a vmapped grid of runs with coarse progress.

An algorithm supplies ``start(key, hp) -> (carry, epoch_keys [K])`` and
``epoch(carry, hp, key, k) -> (carry, metrics)``, where ``k`` (the epoch
index, the same for every grid member) is never vmapped, and
``summarise(metrics) -> (env_steps, return_mean)`` of one epoch, for progress.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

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


class Progress(NamedTuple):
    """What a progress callback receives, for the whole grid at once."""

    epoch: jax.Array  # [] epochs done
    env_steps: jax.Array  # [G] env steps sampled so far by each run
    return_mean: jax.Array  # [G] each run's latest mean return


def train_one(start: Callable, epoch: Callable, epochs: int, key: jax.Array, hp):
    """One run: metrics with a leading [K] epoch axis."""
    carry, keys = start(key, hp)
    _, metrics = jax.lax.scan(lambda c, xs: epoch(c, hp, xs[1], xs[0]), carry, (jnp.arange(epochs), keys))
    return metrics


def train_grid(start: Callable, epoch: Callable, summarise: Callable, epochs: int, keys: jax.Array, hp,
               progress: Callable | None = None, every: int | None = None):
    """G runs in lockstep, vmapped inside one scan over epochs: metrics [G, K, ...], equal to vmap(train_one).

    If given, ``progress(Progress)`` is called on the host (a
    ``jax.debug.callback``, once for the whole grid) after every ``every``
    epochs; by default about 20 times per run.
    """
    carry, epoch_keys = jax.vmap(start)(keys, hp)  # epoch_keys [G, K]
    every = every or max(1, epochs // 20)

    def body(carry, xs):
        carry, steps = carry
        k, key = xs
        carry, metrics = jax.vmap(epoch, (0, 0, 0, None))(carry, hp, key, k)
        new_steps, latest = jax.vmap(summarise)(metrics)
        steps = steps + new_steps.astype(jnp.int32)
        if progress is not None:
            report = Progress(k + 1, steps, latest)
            jax.lax.cond((k + 1) % every == 0, lambda r: jax.debug.callback(progress, r, ordered=True),
                         lambda r: None, report)
        return (carry, steps), metrics

    steps = jnp.zeros(len(keys), jnp.int32)
    _, metrics = jax.lax.scan(body, (carry, steps), (jnp.arange(epochs), jnp.swapaxes(epoch_keys, 0, 1)))
    return jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), metrics)


def ended_mean(return_sum: jax.Array, ended: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(mean return, count) of the training episodes that ended in an epoch (NaN mean if none did), from
    per-iteration sums of their returns and counts, each [iterations]."""
    count = jnp.sum(ended)
    return jnp.where(count > 0, jnp.sum(return_sum) / jnp.maximum(count, 1), jnp.nan), count


def epoch_trainers(start: Callable, epoch: Callable, schedule: Schedule):
    """``(train, train_grid)`` of an evaluated epoch loop (metrics with ``eval_return_mean``).

    ``train(key, hp) -> metrics [K]``; ``train_grid(keys [G], hp [G], progress=None) -> metrics [G, K]``
    equals ``vmap(train)`` and reports progress after every epoch.
    """

    def summarise(metrics):
        return jnp.int32(schedule.steps_per_epoch), metrics["eval_return_mean"]

    def train(key: jax.Array, hp):
        return train_one(start, epoch, schedule.epochs, key, hp)

    def grid(keys: jax.Array, hp, progress: Callable | None = None):
        return train_grid(start, epoch, summarise, schedule.epochs, keys, hp, progress, every=1)

    return train, grid
