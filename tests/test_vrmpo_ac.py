"""Algorithm 3 (the actor-critic VRMPO): replay, networks, the recursive actor estimate against
exact recomputation, env bookkeeping, the vmapped grid against lone runs, and learning Pendulum."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from vrmpo import envs, episodes, mirror, networks, replay, train
from vrmpo.algos import off_policy, vrmpo_ac
from vrmpo.algos.pg import HParams

QUIET = {"echo": lambda line: None}
TINY = ["env=pendulum", "budget.env_steps=120", "algo.epoch_steps=60", "algo.num_envs=2", "algo.start_steps=20",
        "algo.minibatch=16", "algo.memory=500", "algo.inner_steps=2", "algo.eval_episodes=2"]


def _static(**changes) -> vrmpo_ac.Static:
    base = vrmpo_ac.Static(mirror="lp", step_size="fixed", epochs=2, iterations=30, num_envs=2, horizon=200,
                           memory=500, minibatch=16, inner_steps=2, start_steps=20, critic_lr=1e-3, kappa=0.995,
                           exploration_std=0.2, actor_loss="likelihood", actor_actions="policy",
                           soft_update="target", updates=1, eval_episodes=2, hidden=(400, 300))
    return dataclasses.replace(base, **changes)


def _transitions(start: int, count: int, obs_size=3, action_size=2) -> replay.Transitions:
    x = jnp.arange(start, start + count, dtype=jnp.float32)
    return replay.Transitions(jnp.tile(x[:, None], (1, obs_size)), jnp.tile(x[:, None], (1, action_size)), x,
                              x[:, None] + jnp.zeros(obs_size), (x % 2 == 0).astype(jnp.float32))


def test_replay_ring_buffer_keeps_the_newest_and_samples_only_what_it_holds():
    memory = replay.init(5, 3, 2)
    memory = replay.add(memory, _transitions(0, 3))
    assert int(memory.size) == 3 and int(memory.position) == 3
    held = np.asarray(replay.sample(memory, jax.random.key(0), 200).reward)
    assert set(held) == {0.0, 1.0, 2.0}
    memory = replay.add(memory, _transitions(3, 4))  # 7 written into 5 slots: 0 and 1 overwritten
    assert int(memory.size) == 5 and int(memory.position) == 2
    np.testing.assert_array_equal(memory.data.reward, [5, 6, 2, 3, 4])
    np.testing.assert_array_equal(memory.data.terminated, [0, 1, 1, 0, 1])
    batch = replay.sample(memory, jax.random.key(1), 300)
    assert set(np.asarray(batch.reward)) == {2.0, 3.0, 4.0, 5.0, 6.0}
    np.testing.assert_array_equal(batch.obs[:, 0], batch.reward)  # rows stay together


def test_networks_shapes_bounds_and_independent_critics():
    key = jax.random.key(0)
    actor = networks.actor_init(key, 11, 3)
    assert [w.shape for w, _ in actor] == [(11, 400), (400, 300), (300, 3)]
    obs = 100.0 * jax.random.normal(key, (7, 11))
    action = networks.actor_apply(actor, obs)
    assert action.shape == (7, 3) and float(jnp.max(jnp.abs(action))) <= 1.0
    critic = networks.critic_init(key, 11, 3)
    q = networks.critic_apply(critic, obs, action)
    assert q.shape == (2, 7) and not np.allclose(q[0], q[1])
    explored = vrmpo_ac.explore(actor, obs, key, sigma=5.0)
    assert float(jnp.max(jnp.abs(explored))) <= 1.0


def _fixed_batches(m: int, obs_size=3, action_size=1):
    keys = jax.random.split(jax.random.key(7), m)
    obs = jax.vmap(lambda k: jax.random.normal(k, (16, obs_size)))(keys)
    action = jax.vmap(lambda k: jax.random.uniform(jax.random.fold_in(k, 1), (16, action_size), minval=-1,
                                                   maxval=1))(keys)
    zeros = jnp.zeros((m, 16))
    return replay.Transitions(obs, action, zeros, obs, zeros)


@pytest.mark.parametrize("actor_loss, actor_actions, p", [("likelihood", "policy", 1.5),
                                                          ("likelihood", "replay", 3.0),
                                                          ("literal", "policy", 2.0),
                                                          ("reparam", "policy", 2.0)])
def test_recursive_actor_estimate_equals_exact_recomputation(actor_loss, actor_actions, p):
    """G_{k,0} = g_0(theta_0), G_{k,t} = G_{k,t-1} + g_t(theta_t) - g_t(theta_{t-1}) (eq. 69-72), each
    followed by theta_{t+1} = grad_psi_star(grad_psi(theta_t) - alpha G_t) (eq. 73), recomputed by hand."""
    m, lr, sigma = 4, 0.05, 0.2
    static = _static(actor_loss=actor_loss, actor_actions=actor_actions, exploration_std=sigma, inner_steps=m - 1)
    batches = _fixed_batches(m)
    theta0 = networks.actor_init(jax.random.key(1), 3, 1)
    critic = networks.critic_init(jax.random.key(2), 3, 1)
    noise_keys = jax.random.split(jax.random.key(3), m)

    def grad_fn_at(theta, t):
        batch = jax.tree.map(lambda x: x[t], batches)
        return vrmpo_ac.actor_grad_fn(static, batch, critic, theta, noise_keys[t])

    opt = vrmpo_ac._actor_optimizer(static, HParams(jnp.float32(lr), jnp.float32(p), jnp.float32(0.99)))
    theta_m, estimates, _ = jax.jit(lambda th: vrmpo_ac.actor_steps(opt, th, grad_fn_at, jnp.arange(m)))(theta0)

    def reference_grad(t, theta_now, theta):  # the paper's loss, written out again
        batch = jax.tree.map(lambda x: x[t], batches)
        noise = jax.random.normal(noise_keys[t], batch.action.shape)
        now = networks.actor_apply(theta_now, batch.obs)
        q_of = lambda a: jnp.min(networks.critic_apply(critic, batch.obs, a), axis=0)
        if actor_loss == "reparam":
            return jax.grad(lambda th: -jnp.mean(q_of(networks.actor_apply(th, batch.obs) + sigma * noise)))(theta)
        a = jnp.clip(now + sigma * noise, -1, 1) if actor_actions == "policy" else batch.action
        adv = q_of(a)
        if actor_loss == "likelihood":
            adv = (adv - q_of(now)) / (jnp.std(adv - q_of(now)) + 1e-6)
        logp = lambda th: -0.5 * jnp.sum((a - networks.actor_apply(th, batch.obs)) ** 2, -1) / sigma**2
        return jax.grad(lambda th: -jnp.mean(logp(th) * adv))(theta)

    psi = mirror.lp(p)
    thetas, G = [theta0], None
    for t in range(m):
        if t == 0:
            G = reference_grad(0, thetas[0], thetas[0])
        else:
            delta = jax.tree.map(jnp.subtract, reference_grad(t, thetas[t], thetas[t]),
                                 reference_grad(t, thetas[t], thetas[t - 1]))
            G = jax.tree.map(jnp.add, G, delta)
        got = jax.tree.map(lambda x, t=t: x[t], estimates)
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(G)):
            np.testing.assert_allclose(a, b, rtol=2e-4, atol=1e-6 * float(jnp.max(jnp.abs(b))) + 1e-9)
        dual = jax.tree.map(lambda g, d: d - lr * g, G, psi.grad_psi(thetas[t]))
        thetas.append(psi.grad_psi_star(dual))
    for a, b in zip(jax.tree.leaves(theta_m), jax.tree.leaves(thetas[-1])):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4)  # float32 mirror links, flat vs per leaf


class _Counter:
    """obs = [t]; reward = 1 + the applied action; terminates at t = 3 when ``terminates``."""

    def __init__(self, terminates: bool):
        self.terminates = terminates

    def reset(self, key):
        return jnp.zeros(1), jnp.zeros([], jnp.int32)

    def step(self, key, state, action):
        t = state + 1
        return t.astype(jnp.float32)[None], t, 1.0 + action[0], (t >= 3) & self.terminates


@pytest.mark.parametrize("terminates", [True, False])
def test_env_steps_keep_terminated_apart_from_truncated_and_reset(terminates):
    env, horizon = _Counter(terminates), 3 if terminates else 2
    state = episodes.reset(env, jax.random.key(0), 2)
    action = jnp.full((2, 1), 1.0)  # reward 2
    flags, ended = [], []
    for i in range(6):
        length = state.episode_length
        out = episodes.step(env, horizon, state, action, jax.random.key(i))
        flags.append(np.asarray(out.terminated, np.float32))
        ended.append((float(out.ended_return), int(out.ended)))
        np.testing.assert_array_equal(out.next_obs[:, 0], length + 1)  # the true s'
        np.testing.assert_array_equal(out.reward, [2.0, 2.0])
        state = out.envs
    period = horizon
    for i in range(6):
        end = (i + 1) % period == 0
        assert ended[i] == ((2 * 2.0 * period, 2) if end else (0.0, 0))
        assert flags[i].tolist() == [float(end and terminates)] * 2
    assert int(state.state[0]) == 0 and float(state.obs[0, 0]) == 0.0  # reset after the last end


def test_train_grid_equals_lone_runs_and_metrics_are_finite():
    static = _static()
    env = envs.make("pendulum")
    program = vrmpo_ac.make_train(static, env)
    keys = jax.vmap(jax.random.key)(jnp.arange(3))
    hp = HParams(jnp.asarray([0.004, 0.004, 0.01]), jnp.asarray([2.0, 1.5, 3.0]), jnp.full(3, 0.99))
    grid = jax.jit(program.train_grid)(keys, hp)
    assert set(grid) == {"env_steps", *off_policy.METRICS}
    assert all(v.shape == (3, 2) for v in grid.values())
    np.testing.assert_array_equal(grid["env_steps"], [[60, 120]] * 3)
    for name in ("eval_return_mean", "critic_loss", "q_mean"):
        assert np.isfinite(grid[name]).all(), name
    alone = jax.jit(program.train)(keys[1], jax.tree.map(lambda x: x[1], hp))
    for name, value in alone.items():
        np.testing.assert_allclose(grid[name][1], value, rtol=1e-4, err_msg=name)


@pytest.mark.parametrize("extra", [["algo.soft_update=online"],  # the others: 20-30 s of compile each
                                   pytest.param(["algo.actor_loss=reparam"], marks=pytest.mark.slow),
                                   pytest.param(["algo.actor_loss=literal"], marks=pytest.mark.slow),
                                   pytest.param(["algo.actor_actions=replay", "algo.step_size=normalised"],
                                                marks=pytest.mark.slow)])
def test_the_documented_choices_run(extra, run_config, tmp_path):
    frame = train.run(run_config(*TINY, "num_seeds=1", *extra), tmp_path, **QUIET)
    assert len(frame) == 2 and np.isfinite(frame.eval_return_mean).all() and np.isfinite(frame.critic_loss).all()


def test_csv_schema_and_budget(run_config, tmp_path):
    frame = train.run(run_config(*TINY, "num_seeds=2", "sweep.p=[1.5,2]"), tmp_path, **QUIET)
    on_disk = pd.read_csv(tmp_path / "metrics.csv")
    assert list(on_disk.columns) == [
        "env", "backend", "algo", "form", "actor_loss", "mirror", "step_size", "p", "lr", "gamma", "seed", "status",
        "epoch", "iteration", "env_steps", "trajectories", *off_policy.METRICS]
    assert len(on_disk) == 2 * 2 * 2
    assert on_disk.form.unique().tolist() == ["actor_critic"] and on_disk.algo.unique().tolist() == ["vrmpo"]
    assert on_disk.backend.unique().tolist() == ["gymnax"]
    assert on_disk.env_steps.max() == 120 and on_disk.iteration.max() == 60
    pd.testing.assert_frame_equal(on_disk, frame, check_dtype=False, rtol=1e-6)


@pytest.mark.slow
def test_learns_pendulum_well_above_a_random_policy(run_config, tmp_path):
    """Random actions score about -1200 on Pendulum-v1; 12k env steps bring Algorithm 3 near -200."""
    frame = train.run(run_config("env=pendulum", "num_seeds=2", "budget.env_steps=12000", "algo.epoch_steps=1000",
                                 "algo.num_envs=4", "algo.start_steps=1000", "algo.memory=100000"),
                      tmp_path, **QUIET)
    first = frame[frame.epoch == 1].train_return_mean.mean()
    last = frame[frame.epoch > 9].groupby("seed")[["train_return_mean", "eval_return_mean"]].mean()
    assert first < -1000
    assert (last.train_return_mean > -600).all(), last
    assert (last.eval_return_mean > -700).all(), last
