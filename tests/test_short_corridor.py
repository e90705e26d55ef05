"""Short Corridor: transitions, the analytic value against Monte Carlo, unbiased gradient estimates."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vrmpo import policies
from vrmpo.envs import short_corridor as sc
from vrmpo.rollout import Trajectories, gradient_fns, rollout, step_weights, surrogate_loss

ENV = sc.ShortCorridor()
POLICY = policies.linear_softmax(ENV)


def theta_for(p_right):
    return jnp.array([0.5, -0.5]) * jnp.log(p_right / (1 - p_right))


@pytest.mark.parametrize("start, action, nxt", [
    (0, sc.RIGHT, 1), (0, sc.LEFT, 0),  # left in the first state stays put
    (1, sc.RIGHT, 0), (1, sc.LEFT, 2),  # the middle state reverses the actions
    (2, sc.RIGHT, sc.GOAL), (2, sc.LEFT, 1),
])
def test_transitions(start, action, nxt):
    _, state, reward, terminated = ENV.step(jax.random.key(0), sc.State(jnp.int32(start)), jnp.int32(action))
    assert int(state.position) == nxt
    assert float(reward) == -1.0
    assert bool(terminated) == (nxt == sc.GOAL)


def test_features_and_policy_match_the_paper():
    assert np.array_equal(ENV.features(jnp.zeros(3)), np.eye(2))  # phi(s,right)=[1,0], phi(s,left)=[0,1]
    theta = jnp.array([0.3, -0.2])
    probs = jax.nn.softmax(POLICY.logits(theta, jnp.zeros(3)))
    np.testing.assert_allclose(probs[sc.RIGHT], sc.p_right(theta), rtol=1e-6)
    init = jax.vmap(POLICY.init)(jax.random.split(jax.random.key(0), 1000))
    assert float(init.min()) >= -0.5 and float(init.max()) <= 0.5 and float(init.std()) > 0.25


def test_analytic_value_closed_form_and_optimum():
    for p in [0.05, 0.2, 0.5, 0.8, 0.95]:
        np.testing.assert_allclose(sc.start_value(p), (2 * p - 4) / (p * (1 - p)), rtol=1e-5)
    grid = jnp.linspace(0.01, 0.99, 9801)
    values = jax.vmap(sc.start_value)(grid)
    assert abs(float(grid[jnp.argmax(values)]) - (2 - 2**0.5)) < 2e-4
    np.testing.assert_allclose(sc.start_value(sc.OPTIMAL_P_RIGHT), -11.657, atol=1e-3)
    np.testing.assert_allclose(sc.start_value(0.05), -82.1, atol=0.1)  # the hard start


@pytest.mark.parametrize("p", [0.3, 0.6])
def test_analytic_value_matches_monte_carlo(p):
    traj = rollout(jax.random.key(1), ENV, POLICY, theta_for(p), 4000, 400)
    returns = np.asarray(traj.rewards.sum(1))
    assert not bool(traj.truncated.any())
    se = returns.std() / np.sqrt(len(returns))
    assert abs(returns.mean() - float(sc.start_value(p))) < 4 * se


@pytest.mark.parametrize("gradient", ["full_return", "reward_to_go"])
@pytest.mark.parametrize("p", [0.2, 0.7])
def test_mean_estimate_matches_grad_of_analytic_objective(gradient, p):
    theta = theta_for(p)
    traj = rollout(jax.random.key(2), ENV, POLICY, theta, 6000, 400)
    weights = step_weights(traj, 1.0, gradient)

    def one(i):
        single = Trajectories(*(x[i][None] for x in traj))
        return -jax.grad(surrogate_loss)(theta, POLICY, single, weights[i][None])

    g = np.asarray(jax.lax.map(one, jnp.arange(6000), batch_size=500))  # [N, 2] estimates g(tau|theta)
    exact = np.asarray(jax.grad(ENV.exact_objective)(theta))
    se = g.std(0) / np.sqrt(len(g))
    assert np.all(np.abs(g.mean(0) - exact) < 4 * se + 1e-3), (g.mean(0), exact, se)
    assert np.linalg.norm(exact) > 4 * np.linalg.norm(se)  # the test can tell a wrong sign or scale


def test_reward_to_go_is_less_noisy_than_full_return():
    theta = theta_for(0.3)
    traj = rollout(jax.random.key(3), ENV, POLICY, theta, 2000, 400)
    spread = {}
    for gradient in ["full_return", "reward_to_go"]:
        w = step_weights(traj, 1.0, gradient)
        g = jax.vmap(lambda i, w=w: jax.grad(surrogate_loss)(
            theta, POLICY, Trajectories(*(x[i][None] for x in traj)), w[i][None]))(jnp.arange(2000))
        spread[gradient] = float(g.std(0).sum())
    assert spread["reward_to_go"] < spread["full_return"]


def test_masked_steps_carry_no_reward_and_episodes_end_at_the_goal():
    traj = rollout(jax.random.key(4), ENV, POLICY, theta_for(0.5), 64, 300)
    lengths = traj.mask.sum(1)
    np.testing.assert_array_equal(traj.rewards.sum(1), -lengths)
    # a mask is 1...1 0...0: no step after the end counts
    assert bool(jnp.all(jnp.diff(traj.mask, axis=1) <= 0))


def test_importance_weighted_gradient_and_hessian_vector_product_are_unbiased():
    """gradient_fns on trajectories from theta_s: the weighted gradient at another theta estimates
    -grad J(theta), and the Hessian-vector product at theta_s estimates -Hessian J(theta_s) v (exact J)."""
    theta_s, theta, v = theta_for(0.4), theta_for(0.45), jnp.array([1.0, -1.0])
    n = 8000
    traj = rollout(jax.random.key(5), ENV, POLICY, theta_s, n, 400)
    weights = step_weights(traj, 1.0, "reward_to_go")

    def one(i):
        single = Trajectories(*(x[i][None] for x in traj))
        _, weighted, hvp = gradient_fns(POLICY, single, weights[i][None], theta_s)
        return weighted(theta), hvp(v)

    w_est, h_est = (np.asarray(a) for a in jax.lax.map(one, jnp.arange(n), batch_size=500))  # [N, 2] each
    exact_w = -np.asarray(jax.grad(ENV.exact_objective)(theta))
    exact_h = -np.asarray(jax.jvp(jax.grad(ENV.exact_objective), (theta_s,), (v,))[1])
    for est, exact in ((w_est, exact_w), (h_est, exact_h)):
        se = est.std(0) / np.sqrt(n)
        assert np.all(np.abs(est.mean(0) - exact) < 4 * se + 1e-3), (est.mean(0), exact, se)
        assert np.linalg.norm(exact) > 4 * np.linalg.norm(se)  # the test can tell a wrong sign or scale
    # the batch functions are the means of the per-trajectory ones; at theta_s the weights are 1
    grad_fn, weighted, hvp = gradient_fns(POLICY, traj, weights, theta_s)
    np.testing.assert_allclose(weighted(theta), w_est.mean(0), rtol=2e-4, atol=1e-5)
    np.testing.assert_allclose(hvp(v), h_est.mean(0), rtol=2e-4, atol=1e-5)
    np.testing.assert_allclose(weighted(theta_s), grad_fn(theta_s), rtol=1e-5, atol=1e-6)
    # and the product is the derivative of the weighted gradient along v
    eps = 1e-2
    fd = (weighted(theta_s + eps * v) - weighted(theta_s - eps * v)) / (2 * eps)
    np.testing.assert_allclose(hvp(v), fd, rtol=2e-3, atol=1e-4)
