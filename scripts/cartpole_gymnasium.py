"""A CartPole policy trained with the defaults, scored in gymnax (where it trained) and in Gymnasium's own
CartPole-v1: the same saved policies, the same number of episodes in each.

Usage: python scripts/cartpole_gymnasium.py [--out results/cartpole_gymnasium] [--episodes 50]
                                            [--trajectories N]

Trains ``vrmpo-train env=cartpole`` (the default algo, VRMPO, with its tuned CartPole settings and the
default seeds and budget, or N trajectories per seed) into OUT/run unless a complete run is there, then runs
``vrmpo-eval OUT/run --seed 0`` in gymnax and with ``--env-backend gymnasium``, and writes
OUT/compare.md: per member, mean ± std of the returns in each env, the difference and its standard
error, and OUT/README.md with the commands and the machine.
"""

import argparse
import math
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from vrmpo.results import RUN_FILE, cpu_name, write_text


def sh(*args) -> None:
    print("+", shlex.join(map(str, args)), flush=True)
    subprocess.run([str(a) for a in args], check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("results/cartpole_gymnasium"))
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--trajectories", type=int, help="budget.trajectories (default: the config's)")
    args = parser.parse_args()
    run, start = args.out / "run", time.perf_counter()
    bin_dir = Path(sys.executable).parent
    if not (run / RUN_FILE).is_file():
        budget = [] if args.trajectories is None else [f"budget.trajectories={args.trajectories}"]
        sh(bin_dir / "vrmpo-train", "env=cartpole", *budget, f"hydra.run.dir={run}")
    evals = {}
    for backend in ("run", "gymnasium"):
        where = args.out / f"eval_{'gymnax' if backend == 'run' else backend}"
        sh(bin_dir / "vrmpo-eval", run, "--seed", 0, "--episodes", args.episodes, "--env-backend", backend,
           "--out", where)
        evals[backend] = pd.read_csv(where / "eval.csv")
    rows = []
    for seed, gymnax in evals["run"].groupby("seed"):
        gym = evals["gymnasium"][evals["gymnasium"].seed == seed]
        a, b = gymnax["return"], gym["return"]
        se = math.sqrt(a.var() / len(a) + b.var() / len(b))
        rows.append({"seed": seed, "gymnax": f"{a.mean():.1f} ± {a.std():.1f}",
                     "gymnasium": f"{b.mean():.1f} ± {b.std():.1f}", "difference": f"{b.mean() - a.mean():+.1f}",
                     "its SE": f"{se:.1f}"})
    table = pd.DataFrame(rows).to_markdown(index=False)
    both = pd.concat(evals.values())
    total = both.groupby("backend")["return"].agg(["mean", "std", "count"])
    write_text(args.out / "compare.md", table + "\n\n" + total.to_markdown(floatfmt=".1f") + "\n")
    cpu = f"{cpu_name()}, {os.cpu_count()} cores"
    write_text(args.out / "README.md", (
        "# A CartPole policy in gymnax and in Gymnasium\n\n"
        f"- command: `{shlex.join(['python', 'scripts/cartpole_gymnasium.py', *sys.argv[1:]])}`\n"
        f"- machine: {cpu}, CPU only; {time.perf_counter() - start:.0f} s for this call\n"
        f"- the run: `vrmpo-train env=cartpole{'' if args.trajectories is None else f' budget.trajectories={args.trajectories}'}`"
        " (VRMPO's Algorithm 2 with conf/tuned/cartpole_vrmpo.yaml), in run/\n"
        f"- each member's saved policy (a sample of its softmax at each step) played {args.episodes} episodes in "
        "gymnax (`vrmpo-eval run --seed 0`) and in Gymnasium's CartPole-v1 (`--env-backend gymnasium`, "
        "episode i reset with seed i), in eval_gymnax/ and eval_gymnasium/\n\n"
        "Mean ± std of the returns per member; the difference (Gymnasium − gymnax) and its standard error:\n\n"
        + table + "\n"))
    print(table)


if __name__ == "__main__":
    main()
