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
import optax

from vrmpo import estimators
from vrmpo import mirror as mirror_lib
from vrmpo.algos import loop
from vrmpo.rollout import gradient_fns, rollout, step_weights

EPOCH_OUTPUTS = ("last", "uniform")
DIAGNOSTICS = ("grad_norm_exact", "gradient_mapping_norm", "estimate_error")  # per iteration, diagnostics=true


class HParams(NamedTuple):
    """The vmappable hyper-parameters: each a scalar, or [G] under vmap."""

    lr: jax.Array  # alpha of eq. 23/26
    p: jax.Array  # l_p exponent (ignored by the Euclidean map)
    gamma: jax.Array  # discount of R(tau)


@dataclass(frozen=True)
class Static:
    """Choices fixed at compile time."""

    estimator: str
    estimator_options: tuple[tuple[str, float], ...]  # (key, value) pairs for estimators.make
    refresh_prob: float  # PAGE-PG's chance of a big batch at an inner step (estimators with Spec.coin)
    gradient: str  # full_return | reward_to_go
    mirror: str
    epochs: int  # K
    big_batch: int  # N1
    batch: int  # N2
    inner_steps: int  # m - 1
    epoch_output: str  # last | uniform (Algorithm 2, line 8)
    horizon: int
    step_size: str  # fixed (the paper) | normalised (vrmpo.mirror.mirror_descent)
    diagnostics: bool  # log DIAGNOSTICS per iteration (needs exact_objective)

    @property
    def steps_per_epoch(self) -> int:
        return 1 + self.inner_steps


def make_train(static: Static, env, policy, exact_objective: Callable | None = None) -> loop.Program:
    """The method as a ``loop.Program`` of K epochs, pure and jittable.

    ``program.train(key, hparams) -> metrics`` is one run. ``metrics`` maps
    names to arrays of shape [K * m], one entry per policy update:
    ``return_mean`` and ``length_mean`` of the trajectories used at that
    iteration (undiscounted), ``steps`` (real env steps in them),
    ``trajectories`` (how many; PAGE-PG's vary with its coin), and, where
    ``exact_objective`` is given, ``value_exact`` = J(theta) of the policy that
    sampled them. ``program.train_grid(keys [G], hparams [G])`` gives each
    [G, K * m] and equals ``vmap(train)``; ``program.chunk`` runs a grid in
    pieces (``vrmpo.algos.loop``).
    """

    def start(key: jax.Array, hp: HParams):
        init_key, key = jax.random.split(key)
        params = policy.init(init_key)
        estimator, step = _transforms(static, hp)
        return (params, (estimator.init(params), step.init(params))), jax.random.split(key, static.epochs)

    def epoch(carry, hp: HParams, key: jax.Array, k):
        del k
        return _epoch(static, env, policy, exact_objective, _transforms(static, hp), hp, carry, key)

    def summarise(metrics):  # metrics of one epoch, each [m]: all of them must be finite
        return jnp.sum(metrics["steps"]), loop.finite(metrics)

    def act(carry, obs, key):
        """a ~ pi_theta(.|s) for each of obs [n, ...]: the softmax policy the method optimises."""
        logits = jax.vmap(policy.logits, (None, 0))(carry[0], obs)
        return jax.random.categorical(key, logits).astype(jnp.int32)

    return loop.Program(start, epoch, summarise, static.epochs, act)


def _transforms(static: Static, hp: HParams):
    """(estimator, mirror step): applied in turn, they are the whole method (Algorithm 1 / 2), as
    ``optax.chain`` of the two would be, with the estimate G between them kept for the diagnostics."""
    return (estimators.make(static.estimator, **dict(static.estimator_options)),
            mirror_lib.mirror_descent(hp.lr, mirror_lib.make(static.mirror, hp.p), static.step_size))


def diagnostics(static: Static, hp: HParams, exact_objective: Callable, params, estimate) -> dict:
    """Exact per-iteration diagnostics at theta_t = ``params`` with the estimate G_t = ``estimate``:

    ``grad_norm_exact`` = ||grad J(theta_t)||_2;
    ``gradient_mapping_norm`` = ||G^psi_{alpha, <-grad J, .>}(theta_t)||_2, the Bregman gradient mapping
    of eq. 10/13, (theta - theta+) / alpha with theta+ = grad_psi_star(grad_psi(theta) + alpha grad J(theta))
    and alpha = lr (for p = 2 it is grad J itself);
    ``estimate_error`` = ||G_t - (-grad J(theta_t))||_2^2, G being an estimate of the loss gradient.
    """
    grad = jax.grad(exact_objective)(params)
    mirror = mirror_lib.make(static.mirror, hp.p)
    plus = mirror.grad_psi_star(jax.tree.map(lambda d, g: d + hp.lr * g, mirror.grad_psi(params), grad))
    sq = lambda tree: sum(jnp.sum(x**2) for x in jax.tree.leaves(tree))
    return {"grad_norm_exact": jnp.sqrt(sq(grad)),
            "gradient_mapping_norm": jnp.sqrt(sq(jax.tree.map(lambda a, b: (a - b) / hp.lr, params, plus))),
            "estimate_error": sq(jax.tree.map(jnp.add, estimate, grad))}


def _epoch(static: Static, env, policy, exact_objective, transforms, hp: HParams, carry, key):
    """One epoch: a big batch of N1, then m - 1 inner steps of N2 (Algorithm 2, lines 3-8).

    Returns the next (params, opt_state) and the metrics of its m iterations, each [m].
    """

    spec = estimators.SPECS[static.estimator]
    estimator, step = transforms

    def iteration(params, opt_state, key, num_trajectories: int, refresh: bool):
        # extra keys by fold_in, so the rollouts of the earlier estimators keep their keys
        point_key, coin_key = jax.random.fold_in(key, 1), jax.random.fold_in(key, 2)
        used = num_trajectories
        if spec.coin and not refresh:  # PAGE-PG: a big batch with probability refresh_prob
            refresh = jax.random.bernoulli(coin_key, static.refresh_prob)
            num_trajectories = static.big_batch
            used = jnp.where(refresh, static.big_batch, static.batch)
        theta_s = params if spec.sample_point is None or refresh is True else spec.sample_point(
            opt_state[0], params, point_key)
        traj = rollout(key, env, policy, theta_s, num_trajectories, static.horizon)
        weights = step_weights(traj, hp.gamma, static.gradient)
        keep = jnp.ones(num_trajectories)
        if spec.coin:  # without the big batch, only the first N2 trajectories count (and are counted)
            keep = (jnp.arange(num_trajectories) < used).astype(jnp.float32)
            weights = weights * (keep * num_trajectories / used)[:, None]
        grad_fn, weighted_grad_fn, hvp_fn = gradient_fns(policy, traj, weights, theta_s)
        estimate, estimator_state = estimator.update(grad_fn(params), opt_state[0], params, grad_fn=grad_fn,
                                                     weighted_grad_fn=weighted_grad_fn, hvp_fn=hvp_fn,
                                                     refresh=refresh)
        updates, step_state = step.update(estimate, opt_state[1], params)
        opt_state = (estimator_state, step_state)
        returns = jnp.sum(traj.rewards, axis=1)
        lengths = jnp.sum(traj.mask, axis=1)
        metrics = {"return_mean": jnp.sum(returns * keep) / used, "length_mean": jnp.sum(lengths * keep) / used,
                   "steps": jnp.sum(lengths * keep), "trajectories": jnp.asarray(used, jnp.int32)}
        if exact_objective is not None:
            metrics["value_exact"] = exact_objective(params)
        if static.diagnostics:
            metrics |= diagnostics(static, hp, exact_objective, params, estimate)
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
