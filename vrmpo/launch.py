"""Sharing one machine between the parallel jobs of a Hydra joblib multirun.

Each job of ``hydra/launcher=joblib`` runs in a loky worker process. Before JAX
starts there, ``share_machine`` gives the worker its own slice of the CPU
cores (JAX sizes its thread pool from the affinity mask, jax-ml/jax#1539) and
turns off GPU memory preallocation, so n_jobs processes neither oversubscribe
the cores nor each reserve 75% of the GPU. A worker claims slot i of n_jobs by
holding an exclusive lock on ``<sweep dir>/.slots/i`` for its lifetime, so
concurrent workers never share a slice, whichever jobs they are handed.

``hydra/launcher=submitit_local`` starts every job of the sweep at once as a
subprocess of this machine, all given the same GPUs (its ``gpus_per_node``
first ones; none by default), so there ``share_machine`` only turns off GPU
preallocation. Other launchers' jobs (SLURM) get their own allocation and are
left alone.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from hydra.core.hydra_config import HydraConfig

JOBLIB_LAUNCHER = "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"
SUBMITIT_LOCAL_LAUNCHER = "hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher"
_held: list = []  # the slot lock, kept open while the worker lives


def share_machine() -> tuple[int, ...] | None:
    """In a joblib worker, pins it to its cores and returns them; in a submitit_local job, turns off
    GPU preallocation; elsewhere does nothing."""
    hydra_cfg = HydraConfig.get()
    launcher = hydra_cfg.launcher.get("_target_")
    if launcher == SUBMITIT_LOCAL_LAUNCHER:
        os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    if launcher != JOBLIB_LAUNCHER:
        return None
    cores = sorted(os.sched_getaffinity(0))
    n_jobs = int(hydra_cfg.launcher.n_jobs)
    n_jobs = len(cores) if n_jobs < 1 else min(n_jobs, len(cores))  # joblib's -1 means one per core
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    if not _held:
        slot_dir = Path(hydra_cfg.sweep.dir) / ".slots"
        slot_dir.mkdir(parents=True, exist_ok=True)
        for slot in range(n_jobs):
            lock = open(slot_dir / str(slot), "w")  # noqa: SIM115 - held open on purpose
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                lock.close()
                continue
            _held.append((lock, tuple(cores[slot::n_jobs])))
            break
        else:  # more live workers than slots (a respawn); share all cores rather than fail
            _held.append((None, tuple(cores)))
    mine = _held[0][1]
    os.sched_setaffinity(0, mine)
    return mine
