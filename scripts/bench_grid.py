"""Benchmark P2: a vmapped (8 seeds x 3 p) grid in one compiled call against the same 24 runs one by one.

Usage: python scripts/bench_grid.py [--env short_corridor] [--algo vrmpo] [--trajectories 2000] [--repeats 3]

The sequential side builds and jits each configuration afresh, as a loop of
separate vrmpo-train calls would (minus process start-up). Times are wall
clock on whatever machine runs this; compile and run are reported apart.
"""

import argparse
import platform
import time

import jax
import numpy as np
from hydra import compose, initialize_config_dir

from vrmpo import train
from vrmpo.cli import _conf_dir
from vrmpo.config import from_hydra

SEEDS, PS = 8, (1.5, 2.0, 3.0)


def config(env, algo, trajectories, *overrides):
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        return from_hydra(compose("config", overrides=[f"env={env}", f"algo={algo}",
                                                       f"budget.trajectories={trajectories}", *overrides]))


def timed_run(run):
    """(compile seconds, run seconds) of the run's grid as vrmpo-train runs it (``Program.train_grid``, in one chunk)."""
    program, _ = train.build(run)
    grid = train.make_grid(run)
    t0 = time.perf_counter()
    compiled = jax.jit(program.train_grid).lower(grid.keys(), grid.hparams()).compile()
    t1 = time.perf_counter()
    jax.block_until_ready(compiled(grid.keys(), grid.hparams()))
    return t1 - t0, time.perf_counter() - t1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="short_corridor")
    ap.add_argument("--algo", default="vrmpo")
    ap.add_argument("--trajectories", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    grid_run = config(args.env, args.algo, args.trajectories, f"num_seeds={SEEDS}", f"sweep.p=[{','.join(map(str, PS))}]")
    singles = [config(args.env, args.algo, args.trajectories, f"seed={s}", "num_seeds=1", f"algo.mirror.p={p}")
               for s in range(SEEDS) for p in PS]
    print(f"machine: {platform.processor() or platform.machine()}, {jax.devices()[0].device_kind}, "
          f"jax {jax.__version__}; env={args.env}, algo={args.algo}, {args.trajectories} trajectories per run")
    grid_times, seq_times = [], []
    for r in range(args.repeats):
        grid_times.append(timed_run(grid_run))
        seq = [timed_run(s) for s in singles]
        seq_times.append((sum(c for c, _ in seq), sum(x for _, x in seq)))
        print(f"repeat {r}: grid compile {grid_times[-1][0]:.2f}s run {grid_times[-1][1]:.2f}s | "
              f"24 sequential: compile {seq_times[-1][0]:.2f}s run {seq_times[-1][1]:.2f}s", flush=True)
    g = np.median(np.array(grid_times), axis=0)
    s = np.median(np.array(seq_times), axis=0)
    print(f"median: grid {g.sum():.2f}s (compile {g[0]:.2f}s + run {g[1]:.2f}s); "
          f"sequential {s.sum():.2f}s (compile {s[0]:.2f}s + run {s[1]:.2f}s); "
          f"speed-up {s.sum() / g.sum():.1f}x overall, {s[1] / g[1]:.1f}x on run time alone")


if __name__ == "__main__":
    main()
