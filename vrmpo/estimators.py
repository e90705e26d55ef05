"""Policy-gradient estimators of mirror policy optimization (MPO), as optax transformations.

Every estimator is an ``optax.GradientTransformationExtraArgs``:
``update(g, state, params, *, grad_fn, refresh)`` where

- ``g`` is the batch-mean loss gradient -1/N sum_j g(tau_j | theta_t) at the
  current ``params`` (shaped like params);
- ``grad_fn(theta)`` recomputes that batch-mean loss gradient at any theta on
  the SAME trajectories, which the recursive estimator needs (eq. 28);
- ``refresh`` (a Python bool) marks the big batch that opens an epoch of
  Algorithm 2 (line 3-4).

Each returns the estimate G that the mirror step consumes, so a whole method
is ``optax.chain(estimator, mirror.mirror_descent(lr, psi))``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax


def monte_carlo() -> optax.GradientTransformationExtraArgs:
    """G_t = -g(tau | theta_t), the plain estimate of eq. 14 (VPG and REINFORCE)."""

    def init(params):
        del params
        return optax.EmptyState()

    def update(updates, state, params=None, **extra):
        del params, extra
        return updates, state

    return optax.GradientTransformationExtraArgs(init, update)


class RunningMeanState(NamedTuple):
    count: jax.Array  # [] number of estimates averaged so far (k - 1 before the update)
    mean: optax.Updates  # like params: hat g_{k-1}


def running_mean() -> optax.GradientTransformationExtraArgs:
    """MPO, eq. 20/22: hat g_k = (1/k) g_k + (1 - 1/k) hat g_{k-1}, the mean of all past estimates.

    The mean runs over every iteration of the run; ``refresh`` does not reset it.
    """

    def init(params):
        return RunningMeanState(jnp.zeros([], jnp.int32), jax.tree.map(jnp.zeros_like, params))

    def update(updates, state, params=None, **extra):
        del params, extra
        k = state.count + 1
        mean = jax.tree.map(lambda m, g: m + (g - m) / k, state.mean, updates)
        return mean, RunningMeanState(k, mean)

    return optax.GradientTransformationExtraArgs(init, update)


class RecursiveState(NamedTuple):
    estimate: optax.Updates  # like params: G_{k,t-1}
    prev_params: optax.Params  # like params: theta_{k,t-1}


def recursive() -> optax.GradientTransformationExtraArgs:
    """VRMPO, Algorithm 2 and eq. 25/28 (a SARAH/SPIDER-type recursion).

    On ``refresh`` (the big batch of N1 trajectories): G_{k,0} = g (line 4).
    Otherwise, on N2 fresh trajectories from pi_{theta_{k,t}}:
    G_{k,t} = G_{k,t-1} + grad_fn(theta_{k,t}) - grad_fn(theta_{k,t-1}),
    both gradients taken on those same trajectories (eq. 25).
    """

    def init(params):
        return RecursiveState(jax.tree.map(jnp.zeros_like, params), params)

    def update(updates, state, params=None, *, grad_fn: Callable | None = None,
               refresh: bool = False, **extra):
        del extra
        if refresh:
            estimate = updates
        else:
            previous = grad_fn(state.prev_params)
            estimate = jax.tree.map(lambda G, g, h: G + g - h, state.estimate, updates, previous)
        return estimate, RecursiveState(estimate, params)

    return optax.GradientTransformationExtraArgs(init, update)


ESTIMATORS: dict[str, Callable[[], optax.GradientTransformationExtraArgs]] = {
    "monte_carlo": monte_carlo,
    "running_mean": running_mean,
    "recursive": recursive,
}


def make(name: str) -> optax.GradientTransformationExtraArgs:
    """The registered estimator ``name``."""
    if name not in ESTIMATORS:
        raise KeyError(f"unknown estimator {name!r}; choose from {sorted(ESTIMATORS)}")
    return ESTIMATORS[name]()
