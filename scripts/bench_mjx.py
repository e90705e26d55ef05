"""Benchmark: Algorithm 3's training env-steps/s against raw MJX stepping at the same batch, one process.

For each batch size E (``--num-envs``), on whatever device JAX picks:
  raw   - jit(scan(vmap(env.step))) over E envs with uniform random actions, no learning;
  train - the vrmpo-train program (``vrmpo.train.build``) with algo.num_envs=E, one seed, timed after compiling.
Prints a Markdown table and writes it (and the raw numbers as JSON) to ``--out``.

    python scripts/bench_mjx.py --env hopper --num-envs 1 64 --out results/bench_mjx
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
from hydra import compose, initialize_config_dir

from vrmpo import envs, train
from vrmpo.cli import _conf_dir
from vrmpo.config import from_hydra


def raw_steps_per_second(env, num_envs: int, steps: int) -> tuple[float, float]:
    """(env steps/s, compile s) of ``steps`` vmapped steps of ``num_envs`` envs."""
    _, state = jax.vmap(env.reset)(jax.random.split(jax.random.key(0), num_envs))

    def run(state, key):
        def body(state, key):
            action = jax.random.uniform(key, (num_envs, env.action_size), minval=-1.0, maxval=1.0)
            _, state, reward, _ = jax.vmap(env.step)(jax.random.split(key, num_envs), state, action)
            return state, jnp.sum(reward)

        return jax.lax.scan(body, state, jax.random.split(key, steps))

    start = time.perf_counter()
    compiled = jax.jit(run).lower(state, jax.random.key(1)).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(state, jax.random.key(1)))  # warm
    start = time.perf_counter()
    jax.block_until_ready(compiled(state, jax.random.key(2)))
    return num_envs * steps / (time.perf_counter() - start), compile_s


def train_steps_per_second(env_name: str, num_envs: int, iterations: int, seeds: int) -> tuple[float, float]:
    """(env steps/s, compile s) of vrmpo-train's Algorithm 3 program, learning from the first step."""
    epoch_steps = num_envs * iterations
    overrides = [f"env={env_name}", "algo=vrmpo", f"algo.num_envs={num_envs}", f"algo.epoch_steps={epoch_steps}",
                 f"budget.env_steps={2 * epoch_steps}", "algo.start_steps=0", f"num_seeds={seeds}",
                 "algo.eval_episodes=1"]
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        run = from_hydra(compose("config", overrides=overrides))
    program, static = train.build(run)
    grid = train.make_grid(run)
    start = time.perf_counter()
    compiled = jax.jit(program.train_grid).lower(grid.keys(), grid.hparams()).compile()
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    jax.block_until_ready(compiled(grid.keys(), grid.hparams()))
    return seeds * static.epochs * static.steps_per_epoch / (time.perf_counter() - start), compile_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="hopper")
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1, 64])
    parser.add_argument("--iterations", type=int, default=200, help="training iterations per epoch (2 epochs)")
    parser.add_argument("--raw-steps", type=int, default=1000)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    env = envs.make(args.env)
    device = jax.devices()[0].device_kind
    rows = []
    for e in args.num_envs:
        raw, raw_compile = raw_steps_per_second(env, e, args.raw_steps)
        ours, ours_compile = train_steps_per_second(args.env, e, args.iterations, args.seeds)
        rows.append({"env": args.env, "device": device, "num_envs": e, "seeds": args.seeds,
                     "raw_steps_per_s": raw, "train_steps_per_s": ours, "ratio": ours / raw,
                     "raw_compile_s": raw_compile, "train_compile_s": ours_compile})
        print(json.dumps(rows[-1]), flush=True)
    table = ["| device | env | envs x seeds | raw MJX steps/s | Algorithm 3 training env steps/s | ratio | compile (train) |",
             "|---|---|---|---|---|---|---|"]
    table += [f"| {r['device']} | {r['env']} | {r['num_envs']} x {r['seeds']} | {r['raw_steps_per_s']:,.0f} | "
              f"{r['train_steps_per_s']:,.0f} | {r['ratio']:.3f} | {r['train_compile_s']:.1f} s |" for r in rows]
    print("\n".join(table))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "bench_mjx.md").write_text("\n".join(table) + "\n")
        (args.out / "bench_mjx.json").write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
