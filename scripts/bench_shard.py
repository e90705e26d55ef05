"""Benchmark: one Figure 2 job (MPO, 5 seeds x 13 p = 65 runs in one program) split across 1, 2, ... devices.

Usage: python scripts/bench_shard.py --out DIR [--devices 1,2,4] [--env cartpole] [--lr 0.04]
                                     [--trajectories 200] [--repeats 2]

Each device count runs the job as ``vrmpo-train +experiment=figure2 env=ENV
algo.lr=LR devices=N`` does (``train.run``), ``--repeats`` times, in this one
process, so every count is timed on the same machine in the same call; every
repeat compiles afresh (unless JAX_COMPILATION_CACHE_DIR is set). It reports
compile and run seconds (median over repeats), the run-time speed-up S_N over
one device and the gain per added device (S_N - 1) / (N - 1), how many of the
65 runs have rows identical to one device's, and the mean return over the last
10% of iterations. Writes DIR/bench_shard.{csv,md}
and each run's dir (DIR/runs/N/r), with the machine in the header. On a GPU
host keep NCCL's NVLink multicast off (scripts/shard_gpu.sh sets it).
"""

import argparse
import json
import platform
import subprocess
import time
from pathlib import Path

import jax
import pandas as pd
from hydra import compose, initialize_config_dir

from vrmpo import train
from vrmpo.cli import _conf_dir
from vrmpo.config import from_hydra
from vrmpo.results import METRICS_FILE, RUN_FILE, write_csv, write_text


def config(args, devices: int):
    overrides = ["+experiment=figure2", f"env={args.env}", f"algo.lr={args.lr}",
                 f"budget.trajectories={args.trajectories}", f"devices={devices}"]
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        return from_hydra(compose("config", overrides=overrides))


def machine() -> str:
    kinds = sorted({d.device_kind for d in jax.devices()})
    gpu = ""
    try:
        gpu = subprocess.run(["nvidia-smi", "--query-gpu=name,memory.total", "--format=csv,noheader"],
                             capture_output=True, text=True, timeout=30, check=False).stdout.strip().replace("\n", "; ")
    except (OSError, subprocess.SubprocessError):
        pass
    return (f"{platform.node()}: {platform.processor() or platform.machine()}, {len(jax.devices())} x "
            f"{', '.join(kinds)} ({jax.devices()[0].platform}){f' [{gpu}]' if gpu else ''}, jax {jax.__version__}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--devices", default=None, help="comma-separated device counts (default: 1, 2, 4, ... up to all)")
    ap.add_argument("--env", default="cartpole", choices=("cartpole", "acrobot", "mountain_car"))
    ap.add_argument("--lr", type=float, default=0.04)
    ap.add_argument("--trajectories", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    visible = len(jax.devices())
    counts = ([int(c) for c in args.devices.split(",")] if args.devices
              else sorted({*(2 ** i for i in range(visible.bit_length()) if 2 ** i <= visible), visible}))
    counts = sorted(set(counts))  # 1 first: the reference
    if max(counts) > visible or min(counts) < 1 or 1 not in counts:
        ap.error(f"--devices {args.devices}: give counts from 1 (the baseline) to {visible}, the visible devices")
    header = machine()
    print(header, flush=True)
    rows, reference = [], None  # reference: the first 1-device run's rows, by (seed, p)
    for n in counts:
        for r in range(args.repeats):
            run = config(args, n)
            out = args.out / "runs" / str(n) / str(r)
            start = time.perf_counter()
            train.run(run, out, echo=lambda line: None)
            wall = time.perf_counter() - start
            timing = json.loads((out / RUN_FILE).read_text())["timing"]
            frame = pd.read_csv(out / METRICS_FILE)
            reference = dict(tuple(frame.groupby(["seed", "p"]))) if reference is None else reference
            same = [g.reset_index(drop=True).equals(reference[k].reset_index(drop=True))
                    for k, g in frame.groupby(["seed", "p"])]
            last = frame[frame.iteration > 0.9 * frame.iteration.max()]
            rows.append({"devices": n, "repeat": r, "padded_runs": timing["padded_runs"],
                         "compile_s": timing["compile_s"], "run_s": timing["run_s"], "wall_s": round(wall, 3),
                         "runs_identical_to_1_device": f"{sum(same)}/{len(same)}",
                         "final_return_mean": round(float(last.return_mean.mean()), 3)})
            print(json.dumps(rows[-1]), flush=True)
    frame = pd.DataFrame(rows)
    table = frame.groupby("devices").agg(padded_runs=("padded_runs", "first"), compile_s=("compile_s", "median"),
                                         run_s=("run_s", "median"),
                                         runs_identical=("runs_identical_to_1_device", "first"),
                                         final_return_mean=("final_return_mean", "first"))
    table["speed_up"] = table.run_s.loc[1] / table.run_s
    table["gain_per_added_device"] = (table.speed_up - 1) / (table.index - 1).where(table.index > 1)
    write_csv(frame, args.out / "bench_shard.csv")
    text = (f"# Figure 2 job sharded across devices\n\n{header}\n\n"
            f"`python scripts/bench_shard.py --out {args.out} --devices {','.join(map(str, counts))} "
            f"--env {args.env} --lr {args.lr} --trajectories {args.trajectories} --repeats {args.repeats}`: "
            f"65 runs (5 seeds x 13 p), {args.trajectories} trajectories each; medians over {args.repeats} "
            f"repeats; speed-up is of run time against 1 device; a run is identical when all its rows equal the first 1-device repeat's; the final return is the mean over runs of the last 10% of iterations.\n\n{table.reset_index().to_markdown(index=False)}\n")
    write_text(args.out / "bench_shard.md", text)
    print(text)


if __name__ == "__main__":
    main()
