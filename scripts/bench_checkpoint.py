"""Benchmark: what checkpointing costs a run that holds a full-size replay memory.

Usage: python scripts/bench_checkpoint.py [--seeds 4] [--env-steps 20000] [--memory 1000000]

Runs Algorithm 3 on Pendulum (``algo.memory`` transitions per seed, the
paper's 10^6 by default) twice through ``vrmpo.train.run`` in 10 chunks: with
no checkpoint, and with one after every chunk (9 saves). Prints each run's
training time, the time per save (the difference over the saves), the size of
one checkpoint on disk (orbax compresses the memory's unused zeros), and
whether the two CSVs are byte-identical.
"""

import argparse
import contextlib
import platform
import shutil
import tempfile
import threading
import time
from pathlib import Path

import jax
from hydra import compose, initialize_config_dir

from vrmpo import train
from vrmpo.checkpoint import DIRECTORY
from vrmpo.cli import _conf_dir
from vrmpo.config import from_hydra


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--env-steps", type=int, default=20000)
    parser.add_argument("--memory", type=int, default=1_000_000)
    args = parser.parse_args()
    overrides = ["env=pendulum", "algo=vrmpo", f"num_seeds={args.seeds}", f"budget.env_steps={args.env_steps}",
                 f"algo.epoch_steps={args.env_steps // 10}", f"algo.memory={args.memory}", "checkpoint.chunks=10"]
    print(f"machine: {platform.machine()}, {jax.default_backend()}, jax {jax.__version__}; {' '.join(overrides)}")
    out = Path(tempfile.mkdtemp(prefix="vrmpo-bench-checkpoint-"))
    seconds, largest = {}, [0]
    try:
        for every in (0, 1):
            lines = []

            def watch(stop, root=out / str(every)):
                while not stop.is_set():  # the largest checkpoint seen while the run goes on
                    with contextlib.suppress(OSError):  # absent yet, or orbax renames and deletes as we look
                        largest[0] = max(largest[0], _size(root / DIRECTORY))
                    time.sleep(0.2)

            stop = threading.Event()
            watcher = threading.Thread(target=watch, args=(stop,), daemon=True)  # a failed run must not hang
            watcher.start()
            with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
                run = from_hydra(compose("config", overrides=[*overrides, f"checkpoint.every={every}"]))
            train.run(run, out / str(every), echo=lines.append)
            stop.set()
            watcher.join()
            summary = lines[-1]
            seconds[every] = float(summary.split("run ")[-1].split("s ->")[0])
            print(f"checkpoint.every={every}: run {seconds[every]:.1f}s ({summary.split('; ')[-1]})")
        saves = 9
        print(f"per save: {(seconds[1] - seconds[0]) / saves:.2f}s; one checkpoint on disk: "
              f"{largest[0] / 2**20:.1f} MiB for {args.seeds} seeds x {args.memory:,} transitions")
        same = (out / "0" / "metrics.csv").read_bytes() == (out / "1" / "metrics.csv").read_bytes()
        print(f"CSV byte-identical with and without checkpoints: {same}")
    finally:
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
