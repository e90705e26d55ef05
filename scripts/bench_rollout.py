"""Benchmark P1: the training loop's env-steps/s against raw gymnax stepping and a rollout alone.

Usage: python scripts/bench_rollout.py [--env cartpole] [--trajectories 16] [--iterations 200] [--repeats 3]

All three run in this process at the same batch shape, N = --trajectories
episodes per iteration of at most the env's horizon H, jitted once, timed
after a warm-up call:

- raw: gymnax's own vmapped ``step`` (auto-reset) with uniform random actions,
  N envs x H steps per iteration, every step counted;
- rollout: ``vrmpo.rollout.rollout`` (env + the policy's forward pass, no
  gradient), counting the real steps of the sampled episodes;
- train: one MPO / VRMPO / REINFORCE update per iteration (``Program.train_grid``
  with one member, in one chunk), counting the same real steps; and the same in
  ``checkpoint.chunks`` = 20 chunks with the metrics fetched after each, as
  vrmpo-train runs it, whose cost is the difference.

The rollout and training use the initial policy throughout (lr = 1e-12), so
both see the same episode-length distribution; the ratio train / rollout is
P1's figure (target >= 0.5). Rates are env steps per second of wall clock.
"""

import argparse
import platform
import time
from functools import partial

import gymnax
import jax
import jax.numpy as jnp
import numpy as np
from hydra import compose, initialize_config_dir

from vrmpo import envs, policies, train
from vrmpo.cli import _conf_dir
from vrmpo.config import from_hydra
from vrmpo.rollout import rollout

GYMNAX_IDS = {"cartpole": "CartPole-v1", "acrobot": "Acrobot-v1", "mountain_car": "MountainCar-v0"}


def config(*overrides):
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        return from_hydra(compose("config", overrides=list(overrides)))


def best_time(fn, *args, repeats):
    jax.block_until_ready(fn(*args))  # compile and warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return min(times), out


def raw_rate(gymnax_id, n, horizon, iterations, repeats):
    env, params = gymnax.make(gymnax_id)

    @jax.jit
    def steps(key):
        _obs, state = jax.vmap(env.reset, (0, None))(jax.random.split(key, n), params)

        def body(carry, key):
            state = carry
            a_key, s_key = jax.random.split(key)
            action = jax.random.randint(a_key, (n,), 0, env.num_actions)
            _, state, reward, *_ = jax.vmap(env.step, (0, 0, 0, None))(
                jax.random.split(s_key, n), state, action, params)
            return state, reward

        _, rewards = jax.lax.scan(body, state, jax.random.split(key, iterations * horizon))
        return rewards.sum()

    seconds, _ = best_time(steps, jax.random.key(0), repeats=repeats)
    return n * horizon * iterations / seconds


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="cartpole")
    ap.add_argument("--trajectories", type=int, default=16, help="N, episodes per iteration")
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    n, iters = args.trajectories, args.iterations
    base = config(f"env={args.env}")
    horizon = base.env.horizon
    env = envs.make(base.env.name)
    policy = policies.make(base.env.policy, env, **base.env.policy_options)
    print(f"machine: {platform.processor() or platform.machine()}, {jax.devices()[0].device_kind}, "
          f"{jax.device_count()} device(s), jax {jax.__version__}; env={args.env} (H={horizon}), N={n}, "
          f"{iters} iterations, best of {args.repeats}")

    raw = raw_rate(GYMNAX_IDS[args.env], n, horizon, iters, args.repeats)
    print(f"raw gymnax step (random actions, auto-reset): {raw:,.0f} steps/s")

    params = policy.init(jax.random.key(1))

    @jax.jit
    def rollouts(key):
        def body(total, key):
            traj = rollout(key, env, policy, params, n, horizon)
            return total + jnp.sum(traj.mask), None

        total, _ = jax.lax.scan(body, 0.0, jax.random.split(key, iters))
        return total

    seconds, steps = best_time(rollouts, jax.random.key(2), repeats=args.repeats)
    roll = float(steps) / seconds
    print(f"rollout alone (env + policy forward): {roll:,.0f} steps/s "
          f"({float(steps) / (n * iters):.1f} real steps per episode)")

    for algo, shape in [("reinforce", [f"algo.big_batch={n}"]), ("mpo", [f"algo.big_batch={n}"]),
                        ("vrmpo", [f"algo.big_batch={n}", f"algo.batch={n}", "algo.inner_steps=4"])]:
        run = config(f"env={args.env}", f"algo={algo}", "num_seeds=1", "algo.lr=1e-12",
                     f"budget.trajectories={n * iters}", *shape)
        program, _ = train.build(run)
        grid = train.make_grid(run)
        seconds, metrics = best_time(jax.jit(program.train_grid), grid.keys(), grid.hparams(), repeats=args.repeats)
        steps = float(np.sum(metrics["steps"]))
        rate = steps / seconds
        length, count = train.chunking(program.epochs, run.chunks)
        init, chunk = jax.jit(program.init), jax.jit(partial(program.chunk, length))

        def chunked(keys, hp, init=init, chunk=chunk, count=count):
            state = init(keys, hp)
            for _ in range(count):
                state, metrics = chunk(state, hp)
                jax.device_get(metrics)  # as vrmpo-train fetches each chunk's metrics for its progress line
            return state

        chunked_s, _ = best_time(chunked, grid.keys(), grid.hparams(), repeats=args.repeats)
        print(f"train {algo:9s}: {rate:,.0f} steps/s = {rate / roll:.2f} x rollout, {rate / raw:.2f} x raw "
              f"({seconds:.2f}s for {steps:,.0f} steps); in {count} chunks {chunked_s:.2f}s = "
              f"{100 * (chunked_s / seconds - 1):+.1f}%")


if __name__ == "__main__":
    main()
