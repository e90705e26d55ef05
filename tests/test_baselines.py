"""The Table 2 baselines: TD3/DDPG, PPO/TRPO. Pieces against closed forms and reference loops, config
errors, and known answers (PPO and TRPO solve CartPole-v1; TD3 and DDPG learn Pendulum), each run twice
from the same seeds to check that it is deterministic."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vrmpo import envs, networks, replay, train
from vrmpo.algos import off_policy, on_policy, td3, trpo
from vrmpo.algos.pg import HParams
from vrmpo.config import ConfigError


def test_conjugate_gradient_solves_a_symmetric_positive_definite_system():
    m = jax.random.normal(jax.random.key(0), (6, 6))
    a = m @ m.T + 0.5 * jnp.eye(6)
    b = jnp.arange(1.0, 7.0)
    x = trpo.conjugate_gradient(lambda v: a @ v, b, iters=6)  # exact in n steps, up to rounding
    np.testing.assert_allclose(x, np.linalg.solve(np.asarray(a, np.float64), np.asarray(b)), rtol=1e-3)


def test_gaussian_log_prob_kl_and_entropy_match_numerical_integrals():
    head = on_policy.Head(continuous=True)
    old = on_policy.Policy(None, jnp.array([0.3]))
    new = on_policy.Policy(None, jnp.array([-0.4]))
    old_mean, new_mean = jnp.array([[0.5]]), jnp.array([[-0.2]])
    grid = np.linspace(-12.0, 12.0, 24001)
    a, da = jnp.asarray(grid[:, None], jnp.float32), grid[1] - grid[0]
    logp_old = head.log_prob(old, old_mean, a)
    logp_new = head.log_prob(new, new_mean, a)
    p_old = np.exp(np.asarray(logp_old, np.float64))
    assert abs(p_old.sum() * da - 1.0) < 1e-4
    np.testing.assert_allclose(head.kl(old, old_mean, new, new_mean)[0],
                               np.sum(p_old * (logp_old - logp_new)) * da, rtol=1e-3)
    np.testing.assert_allclose(head.entropy(old, old_mean)[0], -np.sum(p_old * logp_old) * da, rtol=1e-3)


def test_softmax_head_kl_is_zero_at_itself_and_matches_the_definition():
    head = on_policy.Head(continuous=False)
    logits_a, logits_b = jnp.array([[1.0, -0.5, 0.2]]), jnp.array([[0.1, 0.4, -1.0]])
    pa, pb = jax.nn.softmax(logits_a[0]), jax.nn.softmax(logits_b[0])
    np.testing.assert_allclose(head.kl(None, logits_a, None, logits_b)[0], np.sum(pa * np.log(pa / pb)), rtol=1e-5)
    assert abs(float(head.kl(None, logits_a, None, logits_a)[0])) < 1e-7
    np.testing.assert_allclose(head.log_prob(None, logits_a, jnp.array([1])), np.log(pa[1]), rtol=1e-5)


def test_gae_matches_a_reference_loop_with_termination_and_truncation():
    rng = np.random.default_rng(0)
    t, e, gamma, lam = 7, 3, 0.9, 0.8
    reward, value, next_value = (rng.normal(size=(t, e)).astype(np.float32) for _ in range(3))
    terminated = np.zeros((t, e), np.float32)
    done = np.zeros((t, e), np.float32)
    terminated[2, 0] = done[2, 0] = 1.0  # env 0 terminates at t=2: no bootstrap
    done[4, 1] = 1.0  # env 1 is truncated at t=4: bootstrap from V(s'), but no advantage carried over
    adv, ret = on_policy.gae(jnp.asarray(reward), jnp.asarray(terminated), jnp.asarray(done), jnp.asarray(value),
                             jnp.asarray(next_value), gamma, lam)
    expected = np.zeros((t, e))
    for j in range(e):
        for i in range(t):
            total, scale = 0.0, 1.0
            for k in range(i, t):
                delta = reward[k, j] + gamma * (1 - terminated[k, j]) * next_value[k, j] - value[k, j]
                total += scale * delta
                if done[k, j]:
                    break
                scale *= gamma * lam
            expected[i, j] = total
    np.testing.assert_allclose(adv, expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ret, expected + value, rtol=1e-5, atol=1e-6)


def test_normaliser_merges_to_the_statistics_of_all_observations():
    rng = np.random.default_rng(1)
    first, second = rng.normal(3.0, 2.0, (50, 4)), rng.normal(-1.0, 0.5, (30, 4))
    start = on_policy.Normaliser(jnp.zeros(4), jnp.ones(4), jnp.float32(1e-4))
    merged = start.merge(jnp.asarray(first, jnp.float32)).merge(jnp.asarray(second, jnp.float32))
    both = np.concatenate([first, second])
    np.testing.assert_allclose(merged.mean, both.mean(0), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(merged.var, both.var(0), rtol=1e-3)


def test_trpo_step_keeps_the_kl_bound_and_does_not_lower_the_surrogate():
    head = on_policy.Head(continuous=False)
    key = jax.random.key(3)
    policy = on_policy.Policy(networks.mlp_init(key, [4, 16, 3]), None)
    obs = jax.random.normal(jax.random.fold_in(key, 1), (256, 4))
    out = head.out(policy, obs)
    action = jax.random.categorical(jax.random.fold_in(key, 2), out).astype(jnp.int32)
    advantage = jax.random.normal(jax.random.fold_in(key, 3), (256,)) + (action == 1)
    batch = on_policy.Batch(obs, action, head.log_prob(policy, out, action), advantage, advantage)
    settings = trpo.Settings(max_kl=0.01, damping=0.1, cg_iters=10, backtrack_iters=10, backtrack_coeff=0.8)
    new, _ = settings.build(head).step(policy, (), batch, None, None)
    new_out = head.out(new, obs)
    kl = float(jnp.mean(head.kl(policy, out, new, new_out)))
    adv = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
    gain = float(jnp.mean(jnp.exp(head.log_prob(new, new_out, action) - batch.log_prob) * adv) - jnp.mean(adv))
    assert 1e-4 < kl <= 0.01 and gain > 0
    assert jnp.mean(jax.nn.softmax(new_out)[:, 1]) > jnp.mean(jax.nn.softmax(out)[:, 1])  # favoured action


def _td3_static(**changes) -> td3.Static:
    base = td3.Static(critics=2, policy_noise=0.2, noise_clip=0.5, policy_delay=2, tau=0.005, exploration_noise=0.1,
                      num_envs=1, memory=64, minibatch=16, start_steps=0, updates=1, eval_episodes=1, hidden=(400, 300),
                      epochs=1, iterations=1, horizon=200)
    return dataclasses.replace(base, **changes)


@pytest.mark.parametrize("delay", [2, 1])
def test_td3_delays_the_actor_and_soft_updates_the_targets(delay):
    env = envs.make("pendulum")
    agent = td3.make_agent(_td3_static(policy_delay=delay, critics=2 if delay == 2 else 1), env)
    learner = agent.init(jax.random.key(0))
    rng = np.random.default_rng(0)
    batch = replay.Transitions(*(jnp.asarray(rng.normal(size=s), jnp.float32) for s in [(64, 3), (64, 1), (64,)]),
                               jnp.asarray(rng.normal(size=(64, 3)), jnp.float32), jnp.zeros(64))
    memory = replay.add(replay.init(64, 3, 1), batch)
    hp = HParams(jnp.float32(1e-3), jnp.float32(jnp.nan), jnp.float32(0.99))
    learn = jax.jit(agent.learn)
    first, _, _ = learn(learner, memory, hp, jax.random.key(1))
    second, _, _ = learn(first, memory, hp, jax.random.key(2))
    same = lambda a, b: all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))
    assert not same(first.critic, learner.critic)  # the critic steps at every update
    assert networks.critic_apply(first.critic, batch.obs, batch.action).shape[0] == (2 if delay == 2 else 1)
    assert same(first.actor, learner.actor) == (delay == 2)  # TD3 leaves the actor alone at odd updates
    stepped = second if delay == 2 else first  # the first update that moved the actor
    assert not same(stepped.actor, learner.actor)
    # the soft update at the actor's step: bar x <- tau x + (1 - tau) bar x
    expected = jax.tree.map(lambda b, x: 0.005 * x + 0.995 * b, learner.actor_target, stepped.actor)
    for got, want in zip(jax.tree.leaves(stepped.actor_target), jax.tree.leaves(expected)):
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)


def test_td3_builds_actor_and_critics_of_the_configured_widths():
    learner = td3.make_agent(_td3_static(hidden=(32, 16)), envs.make("pendulum")).init(jax.random.key(0))
    assert [w.shape for w, _ in learner.actor] == [(3, 32), (32, 16), (16, 1)]
    assert [w.shape for w, _ in learner.critic] == [(2, 4, 32), (2, 32, 16), (2, 16, 1)]  # twin critics stacked


@pytest.mark.parametrize("updates", [1, 3])
def test_off_policy_loop_calls_learn_updates_times_per_iteration_after_the_warm_up(updates):
    """A counting agent: learn returns its count as the critic loss, so the epoch's mean loss is known."""
    env = envs.make("pendulum")
    count = lambda learner, memory, hp, key: (learner + 1, learner.astype(jnp.float32), jnp.float32(0))
    agent = off_policy.Agent(lambda key: jnp.int32(0), lambda learner, obs, key: jnp.zeros((obs.shape[0], 1)),
                             lambda learner, obs: jnp.zeros((obs.shape[0], 1)), count)
    static = _td3_static(num_envs=2, start_steps=4, updates=updates, epochs=2, iterations=5)
    train = off_policy.make_train(static, env, agent).train
    metrics = jax.jit(train)(jax.random.key(0), HParams(jnp.float32(1e-3), jnp.float32(jnp.nan), jnp.float32(0.99)))
    # 2 warm-up iterations, then 3 + 5 iterations of `updates` calls each: counts 0 .. 3u-1, then 3u .. 8u-1
    np.testing.assert_allclose(metrics["critic_loss"], [(3 * updates - 1) / 2, (11 * updates - 1) / 2])
    np.testing.assert_array_equal(metrics["env_steps"], [10, 20])


BAD_CONFIGS = [
    (["env=cartpole", "algo=td3"], "has a deterministic actor for continuous actions, but env=cartpole"),
    (["env=short_corridor", "algo=ppo"], "algo=ppo runs on"),
    (["env=cartpole", "algo=ppo", "sweep.p=[1.5]"], "sweep.p needs a mirror map, and algo=ppo has none"),
    (["env=cartpole", "algo=trpo", "sweep.lr=[0.1]"], "algo=trpo has no learning rate"),
    (["env=cartpole", "algo=ppo", "algo.update.minibatches=7"], "algo.update.minibatches=7 must divide the batch"),
    (["env=cartpole", "algo=ppo", "algo.value_minibatches=3"], "algo.value_minibatches=3 must divide the batch"),
    (["env=cartpole", "algo=ppo", "algo.hidden=[]"], "algo.hidden must be a non-empty list"),
    (["env=cartpole", "algo=ppo", "algo.hidden=[64,0]"], "algo.hidden[1] must be >= 1"),
    (["env=cartpole", "algo=ppo", "algo.rollout_steps=300"],
     "algo.epoch_steps=2000 must be a multiple of algo.num_envs * algo.rollout_steps=300"),
    (["env=cartpole", "algo=ppo", "algo.normalize_observations=3"], "must be true or false, got 3"),
    (["env=cartpole", "algo=ppo", "algo.update.name=sgd"], "algo.update.name='sgd' is unknown; choose from ppo, trpo"),
    (["env=cartpole", "algo=trpo", "algo.update.backtrack_coeff=1"], "algo.update.backtrack_coeff must be in (0.0, 1.0), got 1.0"),
    (["env=pendulum", "algo=td3", "algo.critics=3"], "algo.critics must be in [1, 2], got 3"),
    (["env=pendulum", "algo=ddpg", "algo.tau=0"], "algo.tau must be in (0.0, 1.0], got 0.0"),
    (["env=pendulum", "algo=td3", "algo.updates=0"], "algo.updates must be >= 1"),
]


@pytest.mark.parametrize("overrides, message", BAD_CONFIGS, ids=[" ".join(o) for o, _ in BAD_CONFIGS])
def test_bad_baseline_config_is_one_clear_error(overrides, message, run_config):
    with pytest.raises(ConfigError, match=None) as error:
        run_config(*overrides)
    assert message in str(error.value) and "\n" not in str(error.value)


def _run_twice(run):
    """The compiled grid run twice from the same keys: metrics [G, K] and whether both runs are identical."""
    program, _ = train.build(run)
    grid = train.make_grid(run)
    compiled = jax.jit(program.train_grid).lower(grid.keys(), grid.hparams()).compile()
    first = jax.device_get(compiled(grid.keys(), grid.hparams()))
    second = jax.device_get(compiled(grid.keys(), grid.hparams()))
    identical = all(np.array_equal(first[k], second[k], equal_nan=True) for k in first)
    return first, identical


def _last(metrics, name, fraction=0.2):
    values = np.asarray(metrics[name])
    return values[:, -max(1, round(fraction * values.shape[1])):]


@pytest.mark.slow
def test_ppo_solves_cartpole(run_config):
    """Known answer: mean return >= 475 over the last 20% of epochs (tuned/cartpole_ppo.yaml), every seed."""
    run = run_config("env=cartpole", "algo=ppo", "num_seeds=2", "budget.env_steps=20000")
    metrics, identical = _run_twice(run)
    assert identical
    evaluation = _last(metrics, "eval_return_mean").mean(1)
    training = _last(metrics, "train_return_mean").mean(1)
    assert np.all(evaluation >= 475), evaluation
    assert np.all(training >= 400), training  # the exploring policy is nearly there too
    first = np.asarray(metrics["eval_return_mean"])[:, 0]
    assert np.all(first < 475)  # it was learned, not given


@pytest.mark.slow
def test_trpo_solves_cartpole(run_config):
    """Known answer: every seed's evaluation reaches the maximum, 500, in at least 3 of the 15 epochs of 60k env
    steps (tuned/cartpole_trpo.yaml). Not the last epochs' mean, as for PPO: a TRPO run may fall back after
    solving, and whether one of these two seeds does depends on the CPU's rounding (on one AMD EPYC machine
    seed 0 solves at epoch 8 and ends near 270)."""
    run = run_config("env=cartpole", "algo=trpo", "num_seeds=2", "budget.env_steps=60000")
    metrics, identical = _run_twice(run)
    assert identical
    evaluation = np.asarray(metrics["eval_return_mean"])
    assert np.all((evaluation >= 500).sum(1) >= 3), evaluation
    assert np.all(evaluation[:, 0] < 475)  # it was learned, not given


@pytest.mark.slow
@pytest.mark.parametrize("algo, env_steps, minibatch", [("td3", 6000, 64), ("ddpg", 5000, 32)])
def test_learns_pendulum(algo, env_steps, minibatch, run_config):
    """Known answer: from about -1400 (random) to above -400 within 5-6k env steps (tuned/pendulum_<algo>.yaml,
    smaller mini-batches to save CI time)."""
    run = run_config("env=pendulum", f"algo={algo}", "num_seeds=1", f"budget.env_steps={env_steps}",
                     f"algo.memory={env_steps}", f"algo.minibatch={minibatch}")
    metrics, identical = _run_twice(run)
    assert identical
    evaluation = np.asarray(metrics["eval_return_mean"])
    assert np.all(evaluation[:, 0] < -900), evaluation  # epoch 1 ends the random warm-up
    assert np.all(evaluation[:, -1] > -400), evaluation


@pytest.mark.slow
def test_table2_script_runs_every_algorithm_end_to_end(tmp_path):
    """scripts/table2.py with a tiny budget: the Table-2 tables, Figure 3 and the provenance README."""
    import subprocess
    import sys
    from pathlib import Path

    import pandas as pd

    script = Path(__file__).parents[1] / "scripts" / "table2.py"
    out = tmp_path / "t2"
    tiny = ["--envs", "pendulum", "--env-steps", "400", "--seeds", "2", "--out", str(out)]
    for item in ["algo.epoch_steps=200", "algo.eval_episodes=2", "vrmpo:algo.start_steps=100",
                 "vrmpo:algo.minibatch=16", "vrmpo:algo.memory=1000", "vrmpo:algo.inner_steps=1", "td3:algo.start_steps=100",
                 "ddpg:algo.start_steps=100", "td3:algo.minibatch=16", "ddpg:algo.minibatch=16",
                 "ppo:algo.rollout_steps=100", "ppo:algo.update.minibatches=2", "ppo:algo.value_minibatches=2",
                 "trpo:algo.rollout_steps=100", "trpo:algo.value_epochs=2", "ppo:algo.hidden=[32,32]",
                 "trpo:algo.hidden=[32,32]"]:
        tiny += ["--override", item]
    res = subprocess.run([sys.executable, str(script), *tiny], capture_output=True, text=True, timeout=900, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    frames = {a: pd.read_csv(out / "runs" / f"pendulum_{a}_seeds0-1" / "metrics.csv") for a in
              ["vrmpo", "td3", "ddpg", "ppo", "trpo"]}
    for algo, frame in frames.items():
        assert sorted(frame.epoch.unique()) == [1, 2] and sorted(frame.seed.unique()) == [0, 1], algo
    table = (out / "table2.md").read_text()
    assert table.splitlines()[0] == "| env | vrmpo | td3 | ddpg | ppo | trpo |"
    row = table.splitlines()[2]
    assert row.startswith("| pendulum |") and row.count("**") == 2  # one best cell in bold
    # max-average: the largest across-seed mean over epochs, as vrmpo-report's summary computes it
    ppo = frames["ppo"].groupby("epoch").eval_return_mean.mean().max()
    assert f"{ppo:.2f} (" in row
    assert "\\toprule" in (out / "table2.tex").read_text()
    assert (out / "figure3.png").stat().st_size > 10_000
    assert "budget: 400 env steps per run" in (out / "README.md").read_text()
    assert "| pendulum | 400 x 2 | 400 x 2 | 400 x 2 | 400 x 2 | 400 x 2 |" in table  # each cell's budget
    again = subprocess.run([sys.executable, str(script), *tiny], capture_output=True, text=True, timeout=300, check=False)
    assert again.returncode == 0 and again.stdout.count(", kept") == 5  # resumes without re-running
    # more seeds: only the new one runs; other settings are refused rather than mixed in
    more = [*tiny, "--seeds", "3", "--algos", "ppo"]
    grown = subprocess.run([sys.executable, str(script), *more], capture_output=True, text=True, timeout=300, check=False)
    assert grown.returncode == 0, grown.stderr[-2000:]
    added = pd.read_csv(out / "runs" / "pendulum_ppo_seeds2-2" / "metrics.csv")
    assert sorted(added.seed.unique()) == [2]
    assert "| pendulum | 400 x 3 |" in (out / "table2.md").read_text()
    other = subprocess.run([sys.executable, str(script), *more, "--env-steps", "600"], capture_output=True, text=True,
                           timeout=300, check=False)
    assert other.returncode != 0 and "was made with" in other.stderr and "Traceback" not in other.stderr


def test_table2_ranking_orders_algos_and_places_vrmpo_with_ties():
    import sys
    from pathlib import Path

    import pandas as pd

    sys.path.insert(0, str(Path(__file__).parents[1] / "scripts"))
    import table2

    peak = pd.DataFrame({"vrmpo": [1000.0, -5.0], "td3": [1000.0, -3.0], "ppo": [700.0, np.nan]},
                        index=["inverted_pendulum", "reacher"])
    lines = table2.ranking(peak, table2.ALGOS).splitlines()
    # the paper: InvPendulum 1000 for VRMPO, TD3 and PPO; Reacher VRMPO -0.49 > TD3 -1.47
    assert lines[2] == "| inverted_pendulum | vrmpo = td3 > ppo | vrmpo = td3 = ppo | 1 of 3 | 1 of 3 |"
    assert lines[3] == "| reacher | td3 > vrmpo | vrmpo > td3 | 2 of 2 | 1 of 2 |"
