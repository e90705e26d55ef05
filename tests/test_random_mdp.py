"""The random tabular MDP against its closed form, and the exact diagnostics of the trajectory loop."""

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from vrmpo import policies, train
from vrmpo.algos.pg import DIAGNOSTICS
from vrmpo.envs.random_mdp import RandomMDP
from vrmpo.rollout import Trajectories, rollout, step_weights, surrogate_loss

ENV = RandomMDP()
POLICY = policies.linear_softmax(ENV)
THETA = jax.random.uniform(jax.random.key(3), (15,), minval=-1.0, maxval=1.0)
QUIET = {"echo": lambda line: None}


def test_closed_form_value_matches_monte_carlo_returns():
    traj = rollout(jax.random.key(1), ENV, POLICY, THETA, 8000, 200)
    returns = np.asarray(jnp.sum(traj.rewards, axis=1))
    assert not bool(jnp.any(traj.truncated))
    se = returns.std() / np.sqrt(len(returns))
    assert abs(returns.mean() - float(ENV.exact_objective(THETA))) < 4 * se, (returns.mean(), se)
    lengths = np.asarray(jnp.sum(traj.mask, axis=1))
    assert abs(lengths.mean() - 1 / ENV.termination) < 4 * lengths.std() / np.sqrt(len(lengths))  # geometric


def test_mean_policy_gradient_matches_the_gradient_of_the_closed_form():
    traj = rollout(jax.random.key(2), ENV, POLICY, THETA, 6000, 200)
    weights = step_weights(traj, 1.0, "reward_to_go")

    def one(i):
        single = Trajectories(*(x[i][None] for x in traj))
        return -jax.grad(surrogate_loss)(THETA, POLICY, single, weights[i][None])

    g = np.asarray(jax.lax.map(one, jnp.arange(6000), batch_size=500))
    exact = np.asarray(jax.grad(ENV.exact_objective)(THETA))
    se = g.std(0) / np.sqrt(len(g))
    assert np.all(np.abs(g.mean(0) - exact) < 4 * se + 1e-3), (g.mean(0), exact, se)
    assert np.linalg.norm(exact) > 4 * np.linalg.norm(se)


@pytest.mark.parametrize("env", ["short_corridor", "random_mdp"])
def test_diagnostics_are_exact_and_change_nothing_else(env, run_config, tmp_path):
    args = [f"env={env}", "algo=vrmpo", "num_seeds=2", "budget.trajectories=96", "sweep.p=[1.5,2]", "algo.lr=0.01"]
    plain = train.run(run_config(*args), tmp_path / "plain", **QUIET)
    frame = train.run(run_config(*args, "diagnostics=true"), tmp_path / "diag", **QUIET)
    assert set(DIAGNOSTICS) <= set(frame.columns) and not set(DIAGNOSTICS) & set(plain.columns)
    pd.testing.assert_frame_equal(frame.drop(columns=list(DIAGNOSTICS)), plain)  # the flag changes no sample
    assert np.isfinite(frame[list(DIAGNOSTICS)].to_numpy()).all() and (frame.estimate_error > 0).all()
    # eq. 10: for p = 2 the Bregman gradient mapping is the gradient itself; for p = 1.5 it is not
    two, other = frame[frame.p == 2.0], frame[frame.p == 1.5]
    np.testing.assert_allclose(two.gradient_mapping_norm, two.grad_norm_exact, rtol=1e-3)
    assert not np.allclose(other.gradient_mapping_norm, other.grad_norm_exact, rtol=1e-3)


def test_gradient_mapping_of_an_lp_map_against_its_formula():
    """G = (theta - theta+) / alpha, theta+ = grad_psi_star(grad_psi(theta) + alpha grad J), with the l_p links
    grad_psi(x) = sign(x) |x|^(p-1) / ||x||_p^(p-2) and grad_psi_star(y) = sign(y) |y|^(q-1) / ||y||_q^(q-2)."""
    import dataclasses

    from vrmpo.algos import pg

    p, lr = 1.5, 0.05
    q = p / (p - 1)
    static = dataclasses.make_dataclass("S", ["mirror"])("lp")
    hp = pg.HParams(jnp.float32(lr), jnp.float32(p), jnp.float32(1.0))
    theta = np.array([0.3, -1.2, 0.7], np.float64)
    objective = lambda t: -jnp.sum(jnp.cos(t)) + t[0] * t[1]  # any smooth J
    grad = np.asarray(jax.grad(objective)(jnp.asarray(theta, jnp.float32)), np.float64)
    estimate = jnp.array([0.1, 0.2, -0.3])
    out = pg.diagnostics(static, hp, objective, jnp.asarray(theta, jnp.float32), estimate)
    link = lambda x, r: np.sign(x) * np.abs(x) ** (r - 1) / np.linalg.norm(x, r) ** (r - 2)
    plus = link(link(theta, p) + lr * grad, q)
    np.testing.assert_allclose(out["gradient_mapping_norm"], np.linalg.norm((theta - plus) / lr), rtol=1e-4)
    np.testing.assert_allclose(out["grad_norm_exact"], np.linalg.norm(grad), rtol=1e-5)
    np.testing.assert_allclose(out["estimate_error"], np.sum((np.asarray(estimate) + grad) ** 2), rtol=1e-5)
