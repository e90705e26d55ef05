"""Estimators fed exact gradients return exact gradients; the recursion telescopes and restarts."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from vrmpo import estimators

A = jnp.array([[2.0, 0.5], [0.5, 1.0]])


def exact_grad(theta):
    """Gradient of the quadratic loss 1/2 theta^T A theta + sin(theta_0): a non-constant gradient."""
    return {"w": A @ theta["w"] + jnp.array([jnp.cos(theta["w"][0]), 0.0])}


def run(estimator, thetas, refresh_every):
    """Feeds each theta_t with grad_fn = the exact gradient; returns the estimates G_t."""
    state = estimator.init(thetas[0])
    out = []
    for t, theta in enumerate(thetas):
        G, state = estimator.update(exact_grad(theta), state, theta, grad_fn=exact_grad,
                                    refresh=(t % refresh_every == 0))
        out.append(G["w"])
    return np.stack(out)


def trajectory(n=12):
    key = jax.random.key(0)
    return [{"w": jax.random.normal(k, (2,))} for k in jax.random.split(key, n)]


@pytest.mark.parametrize("name", ["monte_carlo", "recursive"])
@pytest.mark.parametrize("refresh_every", [1, 3, 100])
def test_exact_in_exact_out(name, refresh_every):
    thetas = trajectory()
    G = run(estimators.make(name), thetas, refresh_every)
    np.testing.assert_allclose(G, np.stack([exact_grad(t)["w"] for t in thetas]), rtol=1e-5, atol=1e-5)


def test_running_mean_is_the_arithmetic_mean_of_past_estimates():
    """eq. 20: hat g_k = (1/k) sum_{i<=k} g_i, whatever refresh says; exact when the gradient is constant."""
    thetas = trajectory()
    G = run(estimators.running_mean(), thetas, refresh_every=3)
    g = np.stack([exact_grad(t)["w"] for t in thetas])
    np.testing.assert_allclose(G, np.cumsum(g, 0) / np.arange(1, len(g) + 1)[:, None], rtol=1e-5)
    const = {"w": jnp.array([1.0, -2.0])}
    est = estimators.running_mean()
    state = est.init(const)
    for _ in range(5):
        out, state = est.update(const, state, const, grad_fn=None, refresh=False)
    np.testing.assert_allclose(out["w"], const["w"], rtol=1e-6)


def test_recursive_uses_the_previous_iterate_on_the_same_batch():
    """eq. 28 with a noisy batch gradient b(theta) = exact(theta) + noise_batch: the noise of the
    inner batches cancels, so G_t - exact(theta_t) equals the refresh batch's noise alone."""
    thetas = trajectory(6)
    est = estimators.recursive()
    state = est.init(thetas[0])
    noise0 = {"w": jnp.array([0.3, -0.1])}
    for t, theta in enumerate(thetas):
        noise = noise0 if t == 0 else {"w": jnp.array([float(t), -float(t)])}
        grad_fn = lambda th, n=noise: jax.tree.map(jnp.add, exact_grad(th), n)
        G, state = est.update(grad_fn(theta), state, theta, grad_fn=grad_fn, refresh=(t == 0))
        np.testing.assert_allclose(G["w"] - exact_grad(theta)["w"], noise0["w"], rtol=1e-5, atol=1e-5)


def test_estimators_chain_with_optax_and_jit():
    from vrmpo.mirror import lp, mirror_descent

    theta = {"w": jnp.array([1.0, -1.0])}
    for name in estimators.ESTIMATORS:
        tx = optax.chain(estimators.make(name), mirror_descent(0.1, lp(1.5)))

        @jax.jit
        def step(theta, state, tx=tx):
            updates, state = tx.update(exact_grad(theta), state, theta, grad_fn=exact_grad, refresh=False)
            return optax.apply_updates(theta, updates), state

        state = tx.init(theta)
        th = theta
        for _ in range(3):
            th, state = step(th, state)
        assert bool(jnp.all(jnp.isfinite(th["w"])))


def test_unknown_estimator_lists_choices():
    with pytest.raises(KeyError, match="recursive"):
        estimators.make("svrpg")
