"""Metrics to tidy DataFrames, atomic CSV writes, and reading many runs back."""

from __future__ import annotations

import importlib.metadata
import json
import os
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

METRICS_FILE = "metrics.csv"
INCOMPLETE_FILE = "metrics.incomplete.csv"  # the rows trained before a run stopped early (Stopped)


class Stopped(Exception):
    """A run that failed after training began (a failed save, a full disk, a library's error); its one-line
    message says what failed and where the rows so far and the last checkpoint are."""


RESUME = "run the same command with resume=true to go on"  # the advice when a checkpoint can hold the run


class Interrupted(KeyboardInterrupt):
    """Ctrl-C once training has begun; its message says how to go on (resume or start again)."""


def tidy(metrics: dict[str, np.ndarray], grid: dict[str, np.ndarray], constants: dict[str, object]) -> pd.DataFrame:
    """One row per (grid member, iteration).

    ``metrics`` arrays are [G, T] (per-iteration ``trajectories`` and ``steps``
    among them), ``grid`` columns are [G]. Those two become the cumulative
    sample counts ``trajectories`` and ``env_steps``, the paper's x-axis.
    """
    num_runs, num_iters = next(iter(metrics.values())).shape
    columns = {k: np.repeat(np.asarray(v), num_iters) for k, v in grid.items()}
    columns["iteration"] = np.tile(np.arange(1, num_iters + 1), num_runs)
    columns["trajectories"] = np.cumsum(np.asarray(metrics["trajectories"], np.int64), axis=1).reshape(-1)
    columns["env_steps"] = np.cumsum(np.asarray(metrics["steps"], np.int64), axis=1).reshape(-1)
    for k, v in metrics.items():
        if k not in ("steps", "trajectories"):
            columns[k] = np.asarray(v).reshape(-1)
    return _with_constants(columns, constants)


def tidy_epochs(metrics: dict[str, np.ndarray], grid: dict[str, np.ndarray], constants: dict[str, object],
                iterations_per_epoch: int) -> pd.DataFrame:
    """One row per (grid member, epoch), for the epoch-based loops (Algorithm 3).

    ``metrics`` arrays are [G, K], ``env_steps`` (cumulative) and
    ``train_episodes`` among them; adds ``epoch``, ``iteration`` (policy
    updates so far) and ``trajectories`` (training episodes ended so far).
    """
    num_runs, num_epochs = next(iter(metrics.values())).shape
    columns = {k: np.repeat(np.asarray(v), num_epochs) for k, v in grid.items()}
    epochs = np.arange(1, num_epochs + 1)
    columns["epoch"] = np.tile(epochs, num_runs)
    columns["iteration"] = np.tile(epochs * iterations_per_epoch, num_runs)
    columns["env_steps"] = np.asarray(metrics["env_steps"], np.int64).reshape(-1)
    columns["trajectories"] = np.cumsum(np.asarray(metrics["train_episodes"], np.int64), axis=1).reshape(-1)
    for k, v in metrics.items():
        if k not in columns:
            columns[k] = np.asarray(v).reshape(-1)
    return _with_constants(columns, constants)


def _with_constants(columns: dict[str, np.ndarray], constants: dict[str, object]) -> pd.DataFrame:
    """The frame of ``columns`` with one leading column per constant, in order."""
    frame = pd.DataFrame(columns)
    for i, (k, v) in enumerate(constants.items()):
        frame.insert(i, k, v)
    return frame


@contextmanager
def atomic(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path``, made readable by all and renamed onto it if the block succeeds
    (else deleted): readers never see half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix or ".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Writes ``text`` to ``path`` atomically (``atomic``)."""
    with atomic(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_csv(frame: pd.DataFrame, path: str | os.PathLike) -> Path:
    """Writes ``frame`` to ``path`` atomically (``atomic``), synced to disk before the rename."""
    with atomic(path) as tmp, open(tmp, "w", newline="") as f:
        frame.to_csv(f, index=False, float_format="%.7g")
        f.flush()
        os.fsync(f.fileno())
    return Path(path)


def read_runs(root: str | os.PathLike) -> pd.DataFrame:
    """Concatenates every ``metrics.csv`` under ``root``."""
    files = sorted(Path(root).rglob(METRICS_FILE))
    if not files:
        raise FileNotFoundError(f"no {METRICS_FILE} under {root}")
    return pd.concat([pd.read_csv(f) for f in files], ignore_index=True)


RUN_FILE = "run.json"  # beside a complete metrics.csv: its config key, the config and the diverged runs


def version() -> str:
    """The installed package's version."""
    return importlib.metadata.version("vrmpo")


def cpu_name() -> str:
    """The host CPU's model name (/proc/cpuinfo), else what ``platform`` knows."""
    import platform

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance() -> dict:
    """What made a result: the package version, the git commit of the checkout it ran from (None when
    installed from a wheel; ``dirty`` if it had uncommitted changes), jax's version, backend and devices."""
    import jax

    here = Path(__file__).resolve().parent

    def git(*args) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(here), *args], capture_output=True, text=True, timeout=10,
                                  check=False)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    top = git("rev-parse", "--show-toplevel")
    checkout = top is not None and (Path(top) / "vrmpo") == here
    status = git("status", "--porcelain", "--untracked-files=no") if checkout else None
    return {"version": version(), "commit": git("rev-parse", "HEAD") if checkout else None,
            "dirty": bool(status) if checkout else None, "jax": jax.__version__, "backend": jax.default_backend(),
            "devices": [d.device_kind for d in jax.devices()]}


def write_record(out_dir: str | os.PathLike, key: str, config: dict, diverged: list[dict], timing: dict,
                 policy: str | None = None) -> Path:
    """Marks ``out_dir/metrics.csv`` (and the saved ``policy`` file beside it) complete, written after them,
    atomically: the results of ``key``, with how they were computed (``timing``: devices, compile and run
    seconds; ``provenance``)."""
    record = {"key": key, "metrics": METRICS_FILE, "policy": policy, "diverged": diverged, "timing": timing,
              "provenance": provenance(), "config": config}
    return write_text(Path(out_dir) / RUN_FILE, json.dumps(record, indent=1, default=str) + "\n")


def find_complete(root: str | os.PathLike, key: str) -> Path | None:
    """The directory under ``root`` whose complete results (``run.json`` and ``metrics.csv``) are those of the
    config ``key``, wherever a sweep put them; None if there is none."""
    for record in sorted(Path(root).rglob(RUN_FILE)):
        try:
            found = json.loads(record.read_text()).get("key")
        except (OSError, ValueError):
            continue
        if found == key and (record.parent / METRICS_FILE).is_file():
            return record.parent
    return None
