"""env.backend=gymnasium against Gymnasium used directly: the same actions from the same seeds give the same
observations, rewards, terminations and truncations step by step, through the training envs (auto-reset,
episode returns and lengths, under the grid's vmap) and the evaluation episodes; runs are deterministic
across processes; bad input is one line."""

import os
import subprocess
import sys

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from vrmpo import envs, episodes
from vrmpo.envs.gymnasium_mujoco import IDS, reset_seed

HORIZON = 40  # short, so that the scripted steps cross the time limit as well as terminations


def _reference(name: str, key: jax.Array, actions: np.ndarray, horizon: int):
    """Gymnasium itself: env i seeded as our pool seeds it, stepped with actions[:, i], reset at each end."""
    steps, e = actions.shape[:2]
    keys = jax.random.key_data(jax.random.split(key, e))
    out = {k: [] for k in ("next_obs", "obs", "reward", "terminated", "done", "ended_return")}
    for i in range(e):
        env = gymnasium.make(IDS[name], max_episode_steps=horizon)
        env.reset(seed=reset_seed(np.asarray(keys[i])))
        ret, col = 0.0, {k: [] for k in out}
        for t in range(steps):
            o, r, term, trunc, _ = env.step(actions[t, i].astype(np.float64))
            ret += r
            col["next_obs"].append(o)
            col["reward"].append(r)
            col["terminated"].append(term)
            col["done"].append(term or trunc)
            col["ended_return"].append(ret if term or trunc else 0.0)
            col["obs"].append(env.reset()[0] if term or trunc else o)
            ret = 0.0 if term or trunc else ret
        for k, v in out.items():
            v.append(np.asarray(col[k]))
    return {k: np.stack(v, axis=1) for k, v in out.items()}  # each [T, E, ...]


def _ours(env, keys: jax.Array, actions: jax.Array, horizon: int):
    """Our training envs, vmapped over the members (keys [G]), fed actions [G, T, E, A]."""

    def member(key, acts):
        def body(state, action):
            out = episodes.step(env, horizon, state, action, key)
            return out.envs, (out.next_obs, out.envs.obs, out.reward, out.terminated, out.done, out.ended_return)

        return jax.lax.scan(body, episodes.reset(env, key, acts.shape[1]), acts)[1]

    return jax.jit(jax.vmap(member))(keys, actions)


@pytest.mark.parametrize("name", envs.MUJOCO)
def test_training_envs_step_as_gymnasium_does(name):
    env = envs.make(name, backend="gymnasium", horizon=HORIZON)
    assert (env.obs_size, env.action_high) == (gymnasium.make(IDS[name]).observation_space.shape[0],
                                                gymnasium.make(IDS[name]).action_space.high[0])
    g, steps, e = 2, 3 * HORIZON, 3
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (g, steps, e, env.action_size)).astype(np.float32) * env.action_high
    keys = jax.vmap(jax.random.key)(jnp.arange(g) + 7)
    ours = _ours(env, keys, jnp.asarray(actions), HORIZON)
    for m in range(g):
        ref = _reference(name, keys[m], actions[m], HORIZON)
        for i, k in enumerate(("next_obs", "obs", "reward", "terminated", "done")):
            np.testing.assert_allclose(np.asarray(ours[i][m], np.float64), np.asarray(ref[k], np.float64),
                                       rtol=1e-5, atol=1e-5, err_msg=f"{name} member {m}: {k}")
        np.testing.assert_allclose(ours[5][m], ref["ended_return"].sum(axis=1), rtol=1e-5, atol=1e-4)
        assert ref["done"].any(), "the script must cross at least the time limit"
    if name == "hopper":
        assert ref["terminated"].any() and (ref["done"] & ~ref["terminated"]).any()  # both kinds of end


def test_episode_returns_and_lengths_cross_terminations_and_the_time_limit():
    env = envs.make("hopper", backend="gymnasium", horizon=HORIZON)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (4 * HORIZON, 2, env.action_size)).astype(np.float32)
    key = jax.random.key(3)

    def run(key, acts):
        def body(state, action):
            out = episodes.step(env, HORIZON, state, action, key)
            return out.envs, (out.envs.episode_return, out.envs.episode_length, out.ended)

        return jax.lax.scan(body, episodes.reset(env, key, 2), acts)[1]

    ret, length, ended = jax.jit(run)(key, jnp.asarray(actions))
    ref = _reference("hopper", key, actions, HORIZON)
    want_len, want_ret, n = np.zeros(2, int), np.zeros(2), []
    for t in range(len(actions)):
        want_len += 1
        want_ret += ref["reward"][t]
        want_len[ref["done"][t]] = 0
        want_ret[ref["done"][t]] = 0.0
        np.testing.assert_array_equal(length[t], want_len)
        np.testing.assert_allclose(ret[t], want_ret, rtol=1e-5, atol=1e-4)
        n.append(ref["done"][t].sum())
    np.testing.assert_array_equal(ended, n)
    assert np.asarray(length).max() == HORIZON - 1  # the time limit cuts at HORIZON steps


def test_evaluation_episodes_match_gymnasium_and_hold_ended_envs():
    env = envs.make("inverted_pendulum", backend="gymnasium", horizon=HORIZON)
    w = jnp.asarray([0.5, 2.0, 0.3, 0.4])  # a linear policy that balances for a while, then falls in some episodes

    def act(obs, key=None):
        return jnp.clip(obs @ w, -3.0, 3.0)[:, None]

    key = jax.random.key(5)
    ret, length = jax.jit(lambda k: episodes.evaluate(env, act, k, 4, HORIZON))(key)
    rets, lengths = [], []
    for k in jax.random.key_data(jax.random.split(key, 4)):
        g = gymnasium.make(IDS["inverted_pendulum"], max_episode_steps=HORIZON)
        obs, total, t, end = g.reset(seed=reset_seed(np.asarray(k)))[0], 0.0, 0, False
        while not end:
            obs, r, term, trunc, _ = g.step(np.asarray(act(jnp.asarray(obs[None], jnp.float32))[0], np.float64))
            total, t, end = total + r, t + 1, term or trunc
        rets.append(total)
        lengths.append(t)
    np.testing.assert_allclose(ret, rets, rtol=1e-5)
    np.testing.assert_allclose(length, lengths)


CLI = [sys.executable, "-m", "vrmpo.cli"]
TINY = ["env=hopper", "env.backend=gymnasium", "budget.env_steps=60", "algo.epoch_steps=20", "algo.num_envs=2",
        "algo.eval_episodes=2", "num_seeds=2", "algo.start_steps=10", "algo.minibatch=8", "algo.memory=100",
        "checkpoint.chunks=3"]


@pytest.mark.slow
def test_a_run_is_byte_identical_in_two_processes(tmp_path):
    for d in ("a", "b"):
        res = subprocess.run([*CLI, "algo=td3", *TINY, f"hydra.run.dir={tmp_path / d}"], capture_output=True,
                             text=True, timeout=600, check=False)
        assert res.returncode == 0, res.stderr
    a, b = ((tmp_path / d / "metrics.csv").read_bytes() for d in ("a", "b"))
    assert a == b
    frame = pd.read_csv(tmp_path / "a" / "metrics.csv")
    assert set(frame.backend) == {"gymnasium"} and frame.eval_length_mean.gt(0).all()
    res = subprocess.run([*CLI, "algo=td3", *TINY, f"hydra.run.dir={tmp_path / 'a'}", "resume=true"],
                         capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0 and "skipped, the complete results" in res.stdout  # a finished run is found


@pytest.mark.parametrize(("args", "message"), [
    (["env=pendulum", "+env.backend=gymnasium"], "env.backend: env=pendulum has one simulator"),
    (["env=cartpole", "+env.backend=gymnasium"], "env.backend: env=cartpole has one simulator"),
    (["env=hopper", "env.backend=gym"], "env.backend='gym' is unknown; choose from generalized, gymnasium, mjx"),
    (["env=hopper", "env.backend=gymnasium", "algo=td3", "devices=2"], "devices=2: env.backend=gymnasium steps"),
    (["env=hopper", "env.backend=gymnasium", "algo=td3", "resume=true"], "resume=true: env.backend=gymnasium keeps"),
])
def test_bad_input_is_one_line(args, message, tmp_path):
    res = subprocess.run([*CLI, *args, f"hydra.run.dir={tmp_path / 'r'}"], capture_output=True, text=True,
                         timeout=300, check=False)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert res.stderr.startswith("vrmpo-train: error: ") and message in res.stderr, res.stderr
    assert not (tmp_path / "r" / "metrics.csv").exists()


def test_missing_gymnasium_mujoco_is_one_line(tmp_path):
    (tmp_path / "imageio.py").write_text("raise ImportError('No module named imageio')\n")  # as if not installed
    res = subprocess.run([*CLI, "env=hopper", "env.backend=gymnasium", f"hydra.run.dir={tmp_path / 'r'}"],
                         capture_output=True, text=True, timeout=300, check=False,
                         env={**os.environ, "PYTHONPATH": str(tmp_path)})
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert "env.backend=gymnasium needs gymnasium's MuJoCo envs" in res.stderr
    assert "pip install 'gymnasium[mujoco]'" in res.stderr


@pytest.mark.slow
def test_table2_cpu_sh_runs_on_gymnasium_and_table2_refuses_to_mix_backends(tmp_path):
    """scripts/table2_cpu.sh (table2.py --env-backend gymnasium) with a tiny budget, then table2.py's default."""
    from pathlib import Path

    scripts = Path(__file__).parents[1] / "scripts"
    out = tmp_path / "t2"
    tiny = ["--envs", "inverted_pendulum", "--algos", "ppo", "--env-steps", "64", "--seeds", "1",
            "--override", "algo.epoch_steps=32", "--override", "algo.rollout_steps=16", "--override",
            "algo.eval_episodes=1", "--override", "algo.update.minibatches=1", "--override", "algo.value_minibatches=1",
            "--override", "algo.hidden=[8]"]
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"  # this venv's python
    res = subprocess.run(["bash", str(scripts / "table2_cpu.sh"), str(out), *tiny], capture_output=True, text=True,
                         timeout=600, check=False, env={**os.environ, "PATH": path})
    assert res.returncode == 0, res.stderr[-2000:]
    made = (out / "runs" / "inverted_pendulum_ppo_seeds0-0" / "overrides.txt").read_text()
    assert made.startswith("env=inverted_pendulum algo=ppo env.backend=gymnasium budget.env_steps=64 "), made
    frame = pd.read_csv(out / "runs" / "inverted_pendulum_ppo_seeds0-0" / "metrics.csv")
    assert set(frame.backend) == {"gymnasium"} and frame.eval_length_mean.gt(0).all()
    assert "- env backend: gymnasium (Gymnasium's v5 tasks" in (out / "README.md").read_text()
    mixed = subprocess.run([sys.executable, str(scripts / "table2.py"), *tiny, "--out", str(out)],
                           capture_output=True, text=True, timeout=300, check=False)  # the default MJX backend
    assert mixed.returncode != 0 and "was made with" in mixed.stderr and "Traceback" not in mixed.stderr


INTERRUPTED_CLI = """import sys
from tqdm import tqdm
from vrmpo import cli
update, calls = tqdm.update, []
def interrupting(self, *args):
    calls.append(1)
    if len(calls) == 2:
        raise KeyboardInterrupt
    return update(self, *args)
tqdm.update = interrupting
sys.argv[0] = "vrmpo-train"
cli.main()
"""


@pytest.mark.slow
def test_ctrl_c_says_to_start_again_since_no_checkpoint_holds_the_host_envs(tmp_path):
    res = subprocess.run([sys.executable, "-c", INTERRUPTED_CLI, "algo=td3", *TINY, f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, timeout=600, check=False)  # Ctrl-C after chunk 2
    assert res.returncode == 130, res.stderr
    assert res.stderr.strip().splitlines() == [("vrmpo-train: interrupted; run the same command to start again "
                                               "(env.backend=gymnasium keeps no checkpoints)")]
    assert "stopped in chunk 2/3" in res.stdout and (tmp_path / "metrics.incomplete.csv").is_file()
