"""Speed of env.backend=gymnasium: env steps per second of one MuJoCo task, stepped four ways at each batch.

Usage: python scripts/bench_gymnasium.py [--env hopper] [--envs 1 16 256] [--steps 2000] [--repeats 3]
                                         [--no-mjx] [--out results/bench_gymnasium]

At each batch of E envs, in this process, with uniform random actions, every step counted:

- gymnasium: Gymnasium's own ``SyncVectorEnv`` of E envs (autoreset in its next-step mode), from Python;
- loop: E ``gymnasium.make`` envs stepped in a Python loop with a reset at each end, the work our host
  pool does in its callback;
- ours: ``vrmpo.episodes.step`` on ``env.backend=gymnasium`` inside a jitted ``lax.scan`` (one ordered
  io_callback per step, episode bookkeeping in JAX), as the training loops run it;
- mjx: brax's MJX task of the same name at the same batch, jitted and vmapped (``--no-mjx`` leaves it out).

The host call's cost per step is ours minus loop, and its overhead relative to gymnasium is
ours / gymnasium - 1 in time per step (the target: at most 20 % at 16 envs). Writes ``bench.md`` and
``bench.csv`` to --out.
"""

import argparse
import os
import platform
import shlex
import sys
import time
from pathlib import Path

import gymnasium
import jax
import numpy as np
import pandas as pd

from vrmpo import envs, episodes
from vrmpo.envs.gymnasium_mujoco import IDS, make


def best(fn, repeats: int) -> float:
    fn()  # warm-up (and compile)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def gymnasium_vector(env_id: str, e: int, steps: int, repeats: int) -> float:
    vec = gymnasium.vector.SyncVectorEnv([lambda: make(env_id, 1000) for _ in range(e)])
    vec.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, *vec.action_space.shape)) * vec.single_action_space.high

    def run():
        for a in actions:
            vec.step(a)

    return best(run, repeats)


def python_loop(env_id: str, e: int, steps: int, repeats: int) -> float:
    pool = [make(env_id, 1000) for _ in range(e)]
    for i, env in enumerate(pool):
        env.reset(seed=i)
    high = pool[0].action_space.high
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, e, len(high))) * high

    def run():
        for a in actions:
            for env, ai in zip(pool, a):
                _, _, term, trunc, _ = env.step(ai)
                if term or trunc:
                    env.reset()

    return best(run, repeats)


def scanned(env, e: int, steps: int, repeats: int) -> float:
    """episodes.step of ``env`` (ours or MJX) for ``steps`` steps of ``e`` envs in one jitted scan."""
    key = jax.random.key(0)
    actions = jax.random.uniform(key, (steps, e, env.action_size), minval=-1, maxval=1) * env.action_high

    @jax.jit
    def run(key, actions):
        def body(state, action):
            return episodes.step(env, 1000, state, action, key).envs, None

        return jax.lax.scan(body, episodes.reset(env, key, e), actions)[0].episode_length

    return best(lambda: jax.block_until_ready(run(key, actions)), repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="hopper", choices=sorted(IDS))
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 16, 256])
    parser.add_argument("--steps", type=int, default=2000,
                        help="env steps per measurement at each batch (batch steps = STEPS // E, at least 20)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-mjx", action="store_true", help="leave out brax's MJX task")
    parser.add_argument("--out", type=Path, default=Path("results/bench_gymnasium"))
    args = parser.parse_args()
    ours_env = envs.make(args.env, backend="gymnasium", horizon=1000)
    mjx_env = None if args.no_mjx else envs.make(args.env, backend="mjx")
    rows = []
    for e in args.envs:
        steps = max(args.steps // e, 20)  # batch steps, so each size does about the same env steps
        total = steps * e
        row = {"envs": e, "batch_steps": steps,
               "gymnasium": total / gymnasium_vector(IDS[args.env], e, steps, args.repeats),
               "loop": total / python_loop(IDS[args.env], e, steps, args.repeats),
               "ours": total / scanned(ours_env, e, steps, args.repeats)}
        if mjx_env is not None:
            row["mjx"] = total / scanned(mjx_env, e, steps, args.repeats)
        row["host_call_us_per_step"] = (1 / row["ours"] - 1 / row["loop"]) * e * 1e6
        row["ours_vs_gymnasium"] = row["gymnasium"] / row["ours"] - 1  # > 0: ours is slower by this fraction
        rows.append(row)
        print(", ".join(f"{k} {v:,.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()), flush=True)
    frame = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(args.out / "bench.csv", index=False)
    machine = (f"{platform.machine()}, {os.cpu_count()} CPU cores, JAX on {jax.default_backend()} "
               f"({jax.devices()[0].device_kind}), jax {jax.__version__}, gymnasium {gymnasium.__version__}")
    shown = frame.assign(ours_vs_gymnasium=frame.ours_vs_gymnasium.map("{:+.1%}".format))
    table = shown.to_markdown(index=False, floatfmt=",.0f", intfmt=",")
    (args.out / "bench.md").write_text(
        f"# env.backend=gymnasium speed: {IDS[args.env]}\n\nEnv steps per second (best of {args.repeats}), random "
        f"actions. Command: `{shlex.join(['python', *sys.argv])}`. Machine: {machine}.\n\n{table}\n\n"
        f"gymnasium: SyncVectorEnv; loop: the envs stepped in Python; ours: vrmpo's backend in a jitted scan; "
        f"mjx: brax's MJX task. host_call_us_per_step: ours minus loop, per batch step; ours_vs_gymnasium: "
        f"how much slower ours is than SyncVectorEnv (negative: faster).\n")
    print(f"wrote {args.out / 'bench.md'}")


if __name__ == "__main__":
    main()
