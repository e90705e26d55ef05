"""Mirror maps against references: round trips, jax.grad of psi, the literal link formula, optax.sgd."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from vrmpo import mirror

P_VALUES = [1.05, 1.1, 1.3, 1.5, 2.0, 2.5, 3.0, 5.0, 7.0, 10.0]


def random_tree(key, scale=1.0):
    k1, k2, k3 = jax.random.split(key, 3)
    return {"w": scale * jax.random.normal(k1, (7, 5)), "b": scale * jax.random.normal(k2, (5,)),
            "nested": [scale * jax.random.normal(k3, (3,))]}


def flat(tree):
    return jnp.concatenate([x.ravel() for x in jax.tree.leaves(tree)])


def literal_link(x, p):
    """sign(x)|x|^(p-1) / ||x||_p^(p-2), computed in float64 as the paper writes it."""
    x = np.asarray(x, np.float64)
    norm = np.sum(np.abs(x) ** p) ** (1 / p)
    return np.sign(x) * np.abs(x) ** (p - 1) / norm ** (p - 2)


@pytest.mark.parametrize("p", P_VALUES)
@pytest.mark.parametrize("scale", [1e-10, 1e-3, 1.0, 1e3, 1e10])
def test_round_trip_is_identity(p, scale):
    """At 1e+-10 the literal float32 formula gives inf or NaN for most p (see the next test)."""
    for seed in range(3):
        x = random_tree(jax.random.key(seed), scale)
        m = mirror.lp(p)
        back = m.grad_psi_star(m.grad_psi(x))
        # float32 powers of (|x|/max) lose a few ulps; compare relative to the largest entry.
        err = jnp.max(jnp.abs(flat(back) - flat(x))) / jnp.max(jnp.abs(flat(x)))
        assert bool(jnp.all(jnp.isfinite(flat(back))))
        assert float(err) < 2e-5, (p, scale, float(err))


def test_literal_float32_formula_breaks_where_the_scaled_one_does_not():
    x = 1e10 * flat(random_tree(jax.random.key(0)))
    norm = jnp.sum(jnp.abs(x) ** 10.0) ** 0.1
    literal = jnp.sign(x) * jnp.abs(x) ** 9.0 / norm ** 8.0
    assert not bool(jnp.all(jnp.isfinite(literal)))
    assert bool(jnp.all(jnp.isfinite(mirror.lp(10.0).grad_psi(x))))


@pytest.mark.parametrize("p", [1.1, 1.5, 3.0, 5.0])
def test_link_matches_literal_formula_and_grad_of_psi(p):
    x = random_tree(jax.random.key(1))
    m = mirror.lp(p)
    np.testing.assert_allclose(flat(m.grad_psi(x)), literal_link(flat(x), p), rtol=2e-5, atol=1e-6)
    np.testing.assert_allclose(flat(jax.grad(m.psi)(x)), flat(m.grad_psi(x)), rtol=2e-5, atol=1e-6)
    q = p / (p - 1)
    np.testing.assert_allclose(flat(m.grad_psi_star(x)), literal_link(flat(x), q), rtol=2e-5, atol=1e-6)


def test_one_norm_over_the_whole_tree():
    x = {"a": jnp.array([3.0]), "b": jnp.array([4.0])}
    np.testing.assert_allclose(mirror.lp(2.0).psi(x), 12.5, rtol=1e-6)  # 1/2 (3^2 + 4^2)
    np.testing.assert_allclose(mirror.lp(3.0).psi(x), 0.5 * (27 + 64) ** (2 / 3), rtol=1e-6)


@pytest.mark.parametrize("p", [1.05, 1.5, 3.0, 10.0])
def test_safe_at_zero(p):
    zero = {"a": jnp.zeros(3), "b": jnp.zeros((2, 2))}
    m = mirror.lp(p)
    for out in (m.grad_psi(zero), m.grad_psi_star(zero)):
        assert bool(jnp.all(flat(out) == 0))
    assert float(m.psi(zero)) == 0.0


def test_p_is_traceable_under_vmap_and_jit():
    x = random_tree(jax.random.key(2))
    ps = jnp.array([1.2, 2.0, 4.0])
    batched = jax.jit(jax.vmap(lambda p: flat(mirror.lp(p).grad_psi(x))))(ps)
    for i, p in enumerate([1.2, 2.0, 4.0]):
        np.testing.assert_allclose(batched[i], flat(mirror.lp(p).grad_psi(x)), rtol=1e-6)


def test_p2_step_equals_optax_sgd():
    params = random_tree(jax.random.key(3))
    grads = random_tree(jax.random.key(4))
    for m in (mirror.lp(2.0), mirror.euclidean()):
        tx = mirror.mirror_descent(0.1, m)
        updates, _ = tx.update(grads, tx.init(params), params)
        ref, _ = optax.sgd(0.1).update(grads, optax.sgd(0.1).init(params), params)
        np.testing.assert_allclose(flat(updates), flat(ref), rtol=1e-5, atol=1e-6)


def test_step_is_mirror_descent_and_composes_with_chain():
    params = random_tree(jax.random.key(5))
    grads = random_tree(jax.random.key(6))
    m = mirror.lp(3.0)
    tx = optax.chain(optax.scale(2.0), mirror.mirror_descent(0.05, m))
    updates, _ = tx.update(grads, tx.init(params), params)
    new = optax.apply_updates(params, updates)
    # theta' = grad_psi*(grad_psi(theta) - lr * 2 g), and grad_psi(theta') recovers that dual point.
    dual = jax.tree.map(lambda d, g: d - 0.05 * 2.0 * g, m.grad_psi(params), grads)
    np.testing.assert_allclose(flat(m.grad_psi(new)), flat(dual), rtol=1e-4, atol=1e-6)


def test_step_minimises_the_linearised_bregman_objective():
    """eq. 9: theta' = argmin <G, u> + D_psi(u, theta) / lr; its gradient vanishes at theta'."""
    params = random_tree(jax.random.key(7))
    grads = random_tree(jax.random.key(8))
    m, lr = mirror.lp(1.5), 0.1

    def objective(u):
        inner = sum(jnp.vdot(g, a) for g, a in zip(jax.tree.leaves(grads), jax.tree.leaves(u)))
        lin = sum(jnp.vdot(g, a - b) for g, a, b in zip(
            jax.tree.leaves(m.grad_psi(params)), jax.tree.leaves(u), jax.tree.leaves(params)))
        return inner + (m.psi(u) - m.psi(params) - lin) / lr

    tx = mirror.mirror_descent(lr, m)
    new = optax.apply_updates(params, tx.update(grads, tx.init(params), params)[0])
    assert float(jnp.max(jnp.abs(flat(jax.grad(objective)(new))))) < 1e-3
    assert float(objective(new)) <= float(objective(params))


def test_unknown_mirror_lists_choices():
    with pytest.raises(KeyError, match="euclidean"):
        mirror.make("kl")


@pytest.mark.parametrize("p", [1.1, 1.5, 2.0, 3.0, 5.0])
@pytest.mark.parametrize("lr", [1e-3, 0.1])
def test_normalised_step_has_euclidean_length_lr(p, lr):
    theta = random_tree(jax.random.key(3))
    for scale in [1e-4, 1.0, 1e4]:  # the gradient's scale must not matter
        g = jax.tree.map(lambda x, scale=scale: scale * x, random_tree(jax.random.key(4)))
        step, _ = mirror.mirror_descent(lr, mirror.lp(p), "normalised").update(g, optax.EmptyState(), theta)
        np.testing.assert_allclose(float(jnp.linalg.norm(flat(step))), lr, rtol=1e-3)
        if lr < 0.1 and p > 2:
            continue  # the dual move, alpha*G, is below float32's resolution of grad_psi(theta) here
        # Still a mirror step: grad_psi(theta + step) - grad_psi(theta) is parallel to -G.
        m = mirror.lp(p)
        dual_move = flat(m.grad_psi(optax.apply_updates(theta, step))) - flat(m.grad_psi(theta))
        cosine = -jnp.dot(dual_move, flat(g)) / (jnp.linalg.norm(dual_move) * jnp.linalg.norm(flat(g)))
        assert float(cosine) > 0.999, (p, scale, float(cosine))


def test_normalised_euclidean_step_is_normalised_gradient_descent():
    theta, g = random_tree(jax.random.key(5)), random_tree(jax.random.key(6))
    step, _ = mirror.mirror_descent(0.05, mirror.euclidean(), "normalised").update(g, optax.EmptyState(), theta)
    np.testing.assert_allclose(flat(step), -0.05 * flat(g) / jnp.linalg.norm(flat(g)), atol=1e-6)  # theta + step - theta rounds


def test_normalised_step_of_a_zero_gradient_is_zero():
    theta = random_tree(jax.random.key(7))
    zero = jax.tree.map(jnp.zeros_like, theta)
    step, _ = mirror.mirror_descent(0.1, mirror.lp(3.0), "normalised").update(zero, optax.EmptyState(), theta)
    assert float(jnp.max(jnp.abs(flat(step)))) < 1e-6
