"""One loop for the trajectory policy-gradient family of mirror policy optimization (MPO).

REINFORCE, VPG, MPO (Algorithm 1) and VRMPO (Algorithm 2) differ only in the
injected estimator (``vrmpo.estimators``), the per-trajectory gradient
(``vrmpo.rollout.step_weights``) and the mirror map (``vrmpo.mirror``).

The run is K epochs. Epoch k samples a ``big_batch`` of N1 trajectories and
steps once (Algorithm 2, lines 3-4), then takes ``inner_steps`` = m - 1 steps
on ``batch`` = N2 fresh trajectories each (lines 5-7). With inner_steps = 0
every iteration is one batch of N1 trajectories, as REINFORCE, VPG and MPO use.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from vrmpo import estimators
from vrmpo import mirror as mirror_lib
from vrmpo.algos import loop
from vrmpo.rollout import policy_gradient, rollout, step_weights

EPOCH_OUTPUTS = ("last", "uniform")


class HParams(NamedTuple):
    """The vmappable hyper-parameters: each a scalar, or [G] under vmap."""

    lr: jax.Array  # alpha of eq. 23/26
    p: jax.Array  # l_p exponent (ignored by the Euclidean map)
    gamma: jax.Array  # discount of R(tau)


@dataclass(frozen=True)
class Static:
    """Choices fixed at compile time."""

    estimator: str
    gradient: str  # full_return | reward_to_go
    mirror: str
    epochs: int  # K
    big_batch: int  # N1
    batch: int  # N2
    inner_steps: int  # m - 1
    epoch_output: str  # last | uniform (Algorithm 2, line 8)
    horizon: int
    step_size: str  # fixed (the paper) | normalised (vrmpo.mirror.mirror_descent)

    @property
    def steps_per_epoch(self) -> int:
        return 1 + self.inner_steps

    def trajectories_per_iteration(self) -> np.ndarray:
        """Trajectories sampled at each iteration, shape [K * m]."""
        epoch = [self.big_batch] + [self.batch] * self.inner_steps
        return np.tile(np.asarray(epoch, np.int64), self.epochs)


def make_train(static: Static, env, policy, exact_objective: Callable | None = None):
    """Returns ``(train, train_grid)``, both pure and jittable.

    ``train(key, hparams) -> metrics`` is one run. ``metrics`` maps names to
    arrays of shape [K * m], one entry per policy update: ``return_mean`` and
    ``length_mean`` of the trajectories sampled at that iteration
    (undiscounted), ``steps`` (real env steps in them), and, where
    ``exact_objective`` is given, ``value_exact`` = J(theta) of the policy that
    sampled them.

    ``train_grid(keys [G], hparams [G], progress=None) -> metrics [G, K * m]``
    runs G members in lockstep, vmapped inside one scan over epochs, and equals
    ``vmap(train)``. If given, ``progress(Progress)`` is called on the host
    about 20 times per run (``vrmpo.algos.loop.train_grid``).
    """

    def start(key: jax.Array, hp: HParams):
        init_key, key = jax.random.split(key)
        params = policy.init(init_key)
        return (params, _optimizer(static, hp).init(params)), jax.random.split(key, static.epochs)

    def epoch(carry, hp: HParams, key: jax.Array, k):
        del k
        return _epoch(static, env, policy, exact_objective, _optimizer(static, hp), hp, carry, key)

    def summarise(metrics):  # metrics of one epoch, each [m]
        return jnp.sum(metrics["steps"]), metrics["return_mean"][-1]

    def train(key: jax.Array, hp: HParams) -> dict[str, jax.Array]:
        metrics = loop.train_one(start, epoch, static.epochs, key, hp)
        return jax.tree.map(lambda x: x.reshape(-1), metrics)

    def train_grid(keys: jax.Array, hp: HParams, progress: Callable | None = None):
        metrics = loop.train_grid(start, epoch, summarise, static.epochs, keys, hp, progress)
        return jax.tree.map(lambda x: x.reshape(len(keys), -1), metrics)

    return train, train_grid


def _optimizer(static: Static, hp: HParams) -> optax.GradientTransformationExtraArgs:
    """The estimator chained with the mirror step: the whole method (Algorithm 1 / 2)."""
    return optax.chain(
        estimators.make(static.estimator),
        mirror_lib.mirror_descent(hp.lr, mirror_lib.make(static.mirror, hp.p), static.step_size),
    )


def _epoch(static: Static, env, policy, exact_objective, opt, hp: HParams, carry, key):
    """One epoch: a big batch of N1, then m - 1 inner steps of N2 (Algorithm 2, lines 3-8).

    Returns the next (params, opt_state) and the metrics of its m iterations, each [m].
    """

    def iteration(params, opt_state, key, num_trajectories: int, refresh: bool):
        traj = rollout(key, env, policy, params, num_trajectories, static.horizon)
        weights = step_weights(traj, hp.gamma, static.gradient)

        def grad_fn(theta):
            return policy_gradient(theta, policy, traj, weights)

        updates, opt_state = opt.update(grad_fn(params), opt_state, params, grad_fn=grad_fn, refresh=refresh)
        returns = jnp.sum(traj.rewards, axis=1)
        lengths = jnp.sum(traj.mask, axis=1)
        metrics = {"return_mean": jnp.mean(returns), "length_mean": jnp.mean(lengths),
                   "steps": jnp.sum(lengths)}
        if exact_objective is not None:
            metrics["value_exact"] = exact_objective(params)
        return optax.apply_updates(params, updates), opt_state, metrics

    track = static.epoch_output == "uniform"
    params, opt_state = carry
    pick_key, big_key, inner_key = jax.random.split(key, 3)
    # Algorithm 2, line 8: the epoch's output is theta_{k,t} with t ~ U{0..m}.
    pick = jax.random.randint(pick_key, (), 0, static.steps_per_epoch + 1)
    chosen = params
    params, opt_state, first = iteration(params, opt_state, big_key, static.big_batch, True)
    if track:
        chosen = _select(pick == 1, params, chosen)

    def inner(carry, xs):
        params, opt_state, chosen = carry
        t, key = xs
        params, opt_state, metrics = iteration(params, opt_state, key, static.batch, False)
        if track:
            chosen = _select(pick == t + 1, params, chosen)
        return (params, opt_state, chosen), metrics

    if static.inner_steps:
        (params, opt_state, chosen), rest = jax.lax.scan(
            inner, (params, opt_state, chosen if track else ()),
            (jnp.arange(1, static.steps_per_epoch), jax.random.split(inner_key, static.inner_steps)))
        metrics = jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), first, rest)
    else:
        metrics = jax.tree.map(lambda a: a[None], first)
    return (chosen if track else params, opt_state), metrics


def _select(flag, a, b):
    return jax.tree.map(lambda x, y: jnp.where(flag, x, y), a, b)
