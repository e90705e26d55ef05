"""Policy-gradient estimators of mirror policy optimization (MPO), as optax transformations.

Every estimator is an ``optax.GradientTransformationExtraArgs``:
``update(g, state, params, *, grad_fn, weighted_grad_fn, hvp_fn, refresh)`` where

- ``g`` is the batch-mean loss gradient -1/N sum_j g(tau_j | theta_t) at the
  current ``params`` (shaped like params);
- ``grad_fn(theta)`` recomputes that batch-mean loss gradient at any theta on
  the SAME trajectories, which the recursive estimator needs (eq. 28);
- ``weighted_grad_fn(theta)`` is the importance-weighted one,
  -1/N sum_j w(tau_j | theta) g(tau_j | theta) with
  w(tau | theta) = p(tau | theta) / p(tau | theta_s) = prod_h pi_theta(a_h|s_h) / pi_{theta_s}(a_h|s_h)
  and theta_s the policy that sampled the batch (SVRPG, SRVR-PG, STORM-PG, PAGE-PG);
- ``hvp_fn(v)`` is the Hessian-vector product of the loss estimated on the
  batch at its sampling point theta_s,
  -1/N sum_j [g(tau_j|theta_s) <grad log p(tau_j|theta_s), v> + grad g(tau_j|theta_s) v] (HAPG);
- ``refresh`` marks the big batch that opens an epoch of Algorithm 2
  (line 3-4): a Python bool, or a traced one for PAGE-PG's coin.

Each returns the estimate G that the mirror step consumes, so a whole method
is ``optax.chain(estimator, mirror.mirror_descent(lr, psi))``. ``SPECS`` adds
what the loop must know: where to sample (``sample_point``, HAPG) and whether
the big batch is a coin flip (``refresh_prob``, PAGE-PG).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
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


class RecursionState(NamedTuple):
    estimate: optax.Updates  # like params: G_{t-1}
    prev_params: optax.Params  # like params: theta_{t-1}
    count: jax.Array  # [] iterations so far


def _recursion(correction: Callable, first_only: bool = False) -> optax.GradientTransformationExtraArgs:
    """The recursive estimators: G = g on ``refresh`` (with ``first_only``: only on the run's first
    iteration), else G = ``correction(state, g, params, **extras)``. ``refresh`` may be traced (PAGE-PG)."""

    def init(params):
        return RecursionState(jax.tree.map(jnp.zeros_like, params), params, jnp.zeros([], jnp.int32))

    def update(updates, state, params=None, *, refresh=False, **extra):
        fresh = state.count == 0 if first_only else refresh
        if fresh is True:
            estimate = updates
        else:
            estimate = _where(fresh, updates, correction(state, updates, params, **extra))
        return estimate, RecursionState(estimate, params, state.count + 1)

    return optax.GradientTransformationExtraArgs(init, update)


def _where(flag, a, b):
    """a where the (possibly traced) bool ``flag``, else b, leaf by leaf."""
    if flag is False:
        return b
    return jax.tree.map(lambda x, y: jnp.where(flag, x, y), a, b)


def recursive() -> optax.GradientTransformationExtraArgs:
    """VRMPO, Algorithm 2 and eq. 25/28 (a SARAH/SPIDER-type recursion).

    On ``refresh`` (the big batch of N1 trajectories): G_{k,0} = g (line 4).
    Otherwise, on N2 fresh trajectories from pi_{theta_{k,t}}:
    G_{k,t} = G_{k,t-1} + grad_fn(theta_{k,t}) - grad_fn(theta_{k,t-1}),
    both gradients taken on those same trajectories (eq. 25).
    """
    return _recursion(lambda state, g, params, *, grad_fn, **_: jax.tree.map(
        lambda G, a, b: G + a - b, state.estimate, g, grad_fn(state.prev_params)))


class SnapshotState(NamedTuple):
    snapshot: optax.Params  # like params: theta~, where the last big batch was drawn
    mean: optax.Updates  # like params: mu~, the big batch's gradient there


def svrpg() -> optax.GradientTransformationExtraArgs:
    """SVRPG, Papini et al. 2018 (Algorithm 2; eq. 31 here), SVRG with importance weights.

    On ``refresh`` (N1 trajectories at theta~ = theta_t): mu~ = g, G = mu~. Otherwise,
    on N2 fresh trajectories from theta_t:
    G_t = mu~ + g(theta_t) - 1/N2 sum_j w(tau_j | theta~) g(tau_j | theta~),
    with w(tau | theta~) = p(tau | theta~) / p(tau | theta_t).
    """

    def init(params):
        return SnapshotState(params, jax.tree.map(jnp.zeros_like, params))

    def update(updates, state, params=None, *, weighted_grad_fn: Callable | None = None, refresh=False,
               **extra):
        del extra
        if refresh:
            return updates, SnapshotState(params, updates)
        return jax.tree.map(lambda m, g, h: m + g - h, state.mean, updates, weighted_grad_fn(state.snapshot)), state

    return optax.GradientTransformationExtraArgs(init, update)


def srvr_pg() -> optax.GradientTransformationExtraArgs:
    """SRVR-PG, Xu, Gao and Gu 2020 (Algorithm 1, eq. 3.3): SARAH with importance weights.

    On ``refresh``: G = g (N1 trajectories). Otherwise, on N2 fresh trajectories from theta_t:
    G_t = G_{t-1} + g(theta_t) - 1/N2 sum_j w(tau_j | theta_{t-1}) g(tau_j | theta_{t-1}),
    w(tau | theta_{t-1}) = p(tau | theta_{t-1}) / p(tau | theta_t). VRMPO's ``recursive`` is this without w.
    """
    return _recursion(lambda state, g, params, *, weighted_grad_fn, **_: jax.tree.map(
        lambda G, a, b: G + a - b, state.estimate, g, weighted_grad_fn(state.prev_params)))


def storm_pg(beta: float) -> optax.GradientTransformationExtraArgs:
    """STORM-PG, Yuan et al. 2020 (Algorithm 1, eq. 6): a recursive momentum estimator.

    G_t = beta g(theta_t) + (1 - beta) [G_{t-1} + g(theta_t) - 1/N sum_j w(tau_j | theta_{t-1}) g(tau_j | theta_{t-1})],
    w(tau | theta_{t-1}) = p(tau | theta_{t-1}) / p(tau | theta_t); G_0 = g on the run's first (big)
    batch. STORM-PG is single-loop: later big batches (``refresh``) enter the recursion like any batch.
    beta = 1 is REINFORCE/VPG, beta = 0 is SRVR-PG's recursion.
    """

    def correction(state, g, params, *, weighted_grad_fn, **_):
        previous = weighted_grad_fn(state.prev_params)
        return jax.tree.map(lambda G, a, b: beta * a + (1.0 - beta) * (G + a - b), state.estimate, g, previous)

    return _recursion(correction, first_only=True)


def page_pg() -> optax.GradientTransformationExtraArgs:
    """PAGE-PG, Gargiani et al. 2022 (Algorithm 1, eq. 5): loopless, with a probabilistic big batch.

    With probability ``refresh_prob`` (the loop's coin; ``refresh`` true) G_t = g on N1 fresh
    trajectories from theta_t; otherwise, on N2 fresh trajectories,
    G_t = G_{t-1} + g(theta_t) - 1/N2 sum_j w(tau_j | theta_{t-1}) g(tau_j | theta_{t-1}).
    The update is SRVR-PG's; what differs is that the loop draws the big batch by a coin (``SPECS``).
    """
    return srvr_pg()


def hapg_point(state: RecursionState, params, key: jax.Array):
    """HAPG's sampling point theta_a = a theta_t + (1 - a) theta_{t-1}, a ~ U(0, 1) from ``key``."""
    a = jax.random.uniform(key)
    return jax.tree.map(lambda x, y: a * x + (1.0 - a) * y, params, state.prev_params)


def hapg() -> optax.GradientTransformationExtraArgs:
    """HAPG, Shen et al. 2019 (Algorithm 1, eq. 7-9; eq. 32 here): a Hessian-aided correction, no weights.

    On ``refresh``: G = g (N1 trajectories at theta_t). Otherwise the N2 trajectories come from
    theta_a = a theta_t + (1 - a) theta_{t-1}, a ~ U(0, 1) (``hapg_point`` with the iteration's key), and
    G_t = G_{t-1} + H^(theta_a) (theta_t - theta_{t-1}), H^ the batch's Hessian estimate at theta_a
    (``hvp_fn``: a JAX forward-over-reverse Hessian-vector product), unbiased for
    grad J(theta_t) - grad J(theta_{t-1}) since that is the integral of the Hessian over the segment.
    """
    return _recursion(lambda state, g, params, *, hvp_fn, **_: jax.tree.map(
        jnp.add, state.estimate, hvp_fn(jax.tree.map(jnp.subtract, params, state.prev_params))))


@dataclass(frozen=True)
class Spec:
    """A registered estimator: ``make(**options)`` and what the loop must do for it."""

    make: Callable[..., optax.GradientTransformationExtraArgs]
    options: tuple[str, ...] = ()  # algo.estimator.<option> keys passed to make
    sample_point: Callable | None = None  # (state, params, key) -> theta to sample the inner batches at
    coin: bool = False  # True: the big batch is drawn with probability algo.estimator.refresh_prob


SPECS: dict[str, Spec] = {
    "monte_carlo": Spec(monte_carlo),
    "running_mean": Spec(running_mean),
    "recursive": Spec(recursive),
    "svrpg": Spec(svrpg),
    "srvr_pg": Spec(srvr_pg),
    "storm_pg": Spec(storm_pg, options=("beta",)),
    "page_pg": Spec(page_pg, coin=True),
    "hapg": Spec(hapg, sample_point=hapg_point),
}
ESTIMATORS = tuple(SPECS)


def make(name: str, **options) -> optax.GradientTransformationExtraArgs:
    """The registered estimator ``name`` with its ``options``."""
    if name not in SPECS:
        raise KeyError(f"unknown estimator {name!r}; choose from {sorted(SPECS)}")
    return SPECS[name].make(**options)
