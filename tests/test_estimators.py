"""Estimators fed exact gradients return exact gradients; the recursion telescopes and restarts; the
batch's importance-weighted gradient and Hessian-vector product are unbiased (Short Corridor, exact J)."""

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


def run(estimator, thetas, refresh_every, grad=exact_grad, hessian=None, coin=False):
    """Feeds each theta_t with exact gradients (weights w = 1: the expectation of every batch term) and,
    given ``hessian(theta)``, the exact Hessian-vector product at the estimator's sampling point;
    ``coin``: refresh is a traced bool, as PAGE-PG's loop passes it. Returns the estimates G_t."""
    state = estimator.init(thetas[0])
    out = []
    for t, theta in enumerate(thetas):
        key = jax.random.key(t)
        refresh = t % refresh_every == 0
        if coin and t > 0:
            refresh = jax.random.bernoulli(key, 0.3)
        at = theta if hessian is None or refresh is True else estimators.hapg_point(state, theta, key)
        hvp = None if hessian is None else (lambda v, at=at: {"w": hessian(at) @ v["w"]})
        G, state = estimator.update(grad(theta), state, theta, grad_fn=grad, weighted_grad_fn=grad, hvp_fn=hvp,
                                    refresh=refresh)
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
        tx = optax.chain(estimators.make(name, **PEERS.get(name, {})), mirror_descent(0.1, lp(1.5)))

        @jax.jit
        def step(theta, state, tx=tx):
            updates, state = tx.update(exact_grad(theta), state, theta, grad_fn=exact_grad,
                                       weighted_grad_fn=exact_grad, hvp_fn=lambda v: v, refresh=False)
            return optax.apply_updates(theta, updates), state

        state = tx.init(theta)
        th = theta
        for _ in range(3):
            th, state = step(th, state)
        assert bool(jnp.all(jnp.isfinite(th["w"])))


def quadratic_grad(theta):
    return {"w": A @ theta["w"] + 1.0}


PEERS = {"svrpg": {}, "srvr_pg": {}, "storm_pg": {"beta": 0.3}, "page_pg": {}}


@pytest.mark.parametrize("name", PEERS)
@pytest.mark.parametrize("refresh_every", [1, 4, 100])
def test_peer_fed_exact_gradients_returns_the_exact_gradient(name, refresh_every):
    """Exact inputs (importance weights 1): each correction telescopes to grad f(theta_t)."""
    thetas = trajectory()
    G = run(estimators.make(name, **PEERS[name]), thetas, refresh_every, coin=name == "page_pg")
    np.testing.assert_allclose(G, np.stack([exact_grad(t)["w"] for t in thetas]), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("refresh_every", [1, 4, 100])
def test_hapg_fed_the_exact_hessian_returns_the_exact_gradient(refresh_every):
    """On a quadratic the Hessian is the same at every theta_a, so G_{t-1} + H (theta_t - theta_{t-1}) is exact."""
    thetas = trajectory()
    G = run(estimators.hapg(), thetas, refresh_every, grad=quadratic_grad, hessian=lambda at: A)
    np.testing.assert_allclose(G, np.stack([quadratic_grad(t)["w"] for t in thetas]), rtol=1e-5, atol=1e-5)


def test_hapg_samples_on_the_segment_and_storm_interpolates_vpg_and_srvr():
    state = estimators.hapg().init({"w": jnp.zeros(2)})
    theta = {"w": jnp.array([1.0, 2.0])}
    for i in range(5):
        a = float(estimators.hapg_point(state, theta, jax.random.key(i))["w"][0])
        assert 0.0 <= a <= 1.0
        np.testing.assert_allclose(estimators.hapg_point(state, theta, jax.random.key(i))["w"], [a, 2 * a], rtol=1e-6)
    # noisy inputs: STORM-PG with beta = 1 is the plain estimate, with beta = 0 SRVR-PG's recursion
    thetas = trajectory(6)
    noisy = lambda th: jax.tree.map(lambda x: x + jnp.sin(7.0 * x), exact_grad(th))
    biased = lambda th: jax.tree.map(lambda x: 0.5 * x, noisy(th))

    def feed(est):
        state, out = est.init(thetas[0]), []
        for t, th in enumerate(thetas):
            G, state = est.update(noisy(th), state, th, grad_fn=noisy, weighted_grad_fn=biased, refresh=t == 0)
            out.append(G["w"])
        return np.stack(out)

    np.testing.assert_allclose(feed(estimators.storm_pg(1.0)), np.stack([noisy(t)["w"] for t in thetas]), rtol=1e-6)
    np.testing.assert_allclose(feed(estimators.storm_pg(0.0)), feed(estimators.srvr_pg()), rtol=1e-6)


def test_unknown_estimator_lists_choices():
    with pytest.raises(KeyError, match="recursive"):
        estimators.make("sgd")
