"""Multiruns through Hydra's launcher plugins of the cluster extra, run by the installed vrmpo-train:
every job writes its own metrics.csv with its own rows, and bad input stays one line."""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig

from vrmpo.cli import _conf_dir
from vrmpo.launch import share_machine

TRAIN = str(Path(sys.executable).with_name("vrmpo-train"))  # the entry point of this environment
SEEDS = (3, 7)
JOBS = [f"seed={','.join(map(str, SEEDS))}", "num_seeds=1", "budget.trajectories=40"]


def train(*args, cwd, timeout=600):
    return subprocess.run([TRAIN, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False)


def check_jobs(sweep: Path) -> None:
    """One job per seed, numbered in sweep order; each CSV holds that seed's one VRMPO epoch."""
    assert sorted(p.parent.name for p in sweep.rglob("metrics.csv")) == ["0", "1"]
    for job, seed in enumerate(SEEDS):
        overrides = yaml.safe_load((sweep / str(job) / ".hydra" / "overrides.yaml").read_text())
        assert f"seed={seed}" in overrides
        frame = pd.read_csv(sweep / str(job) / "metrics.csv")
        assert frame.seed.tolist() == [seed] * 5  # N1 = 16, then m - 1 = 4 batches of N2 = 4
        assert frame.iteration.tolist() == [1, 2, 3, 4, 5]
        assert frame.trajectories.tolist() == [16, 20, 24, 28, 32]
        assert set(frame.env) == {"short_corridor"} and set(frame.algo) == {"vrmpo"}
        assert frame.value_exact.notna().all()


def check_bad_input(res, sweep: Path) -> None:
    assert res.returncode == 2, res.stderr
    assert res.stderr.strip().splitlines()[-1] == "vrmpo-train: error: algo.lr must be > 0.0, got 0.0"
    assert "Traceback" not in res.stderr + res.stdout and "Error executing job" not in res.stderr
    assert not list(sweep.rglob("metrics.csv"))


def test_submitit_local_multirun(tmp_path):
    """submitit's local executor: what hydra/launcher=submitit_slurm does on a cluster, here as subprocesses."""
    sweep = tmp_path / "sweep"
    res = train("-m", "hydra/launcher=submitit_local", *JOBS, f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    check_jobs(sweep)
    assert len(list((sweep / ".submitit").glob("*/*_log.out"))) == 2  # each job logged by submitit
    bad = tmp_path / "bad"
    res = train("-m", "hydra/launcher=submitit_local", "algo.lr=0", f"hydra.sweep.dir={bad}", cwd=tmp_path)
    check_bad_input(res, bad)
    assert len(res.stderr.strip().splitlines()) == 1


def test_ray_multirun(tmp_path):
    """Hydra's Ray launcher on a local head of its own (address=local: never a cluster running here),
    2 CPUs, one per job, Ray's files in a fresh short directory (its socket paths must stay short)."""
    ray_dir = tempfile.mkdtemp(prefix="vrmpo-ray-")
    ray = ["hydra/launcher=ray", "hydra.launcher.ray.init.address=local", "+hydra.launcher.ray.init.num_cpus=2",
           "+hydra.launcher.ray.init.include_dashboard=false", "+hydra.launcher.ray.init.logging_level=warning",
           f"+hydra.launcher.ray.init._temp_dir={ray_dir}", "+hydra.launcher.ray.remote.num_cpus=1"]
    try:
        sweep = tmp_path / "sweep"
        res = train("-m", *ray, *JOBS, f"hydra.sweep.dir={sweep}", cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        check_jobs(sweep)
        bad = tmp_path / "bad"
        res = train("-m", *ray, "algo.lr=0", f"hydra.sweep.dir={bad}", cwd=tmp_path)
        check_bad_input(res, bad)
    finally:
        shutil.rmtree(ray_dir, ignore_errors=True)


def test_submitit_local_jobs_do_not_preallocate_the_gpu(monkeypatch):
    """They all run at once on this machine and see the same GPUs; nothing else is changed."""
    monkeypatch.setenv("XLA_PYTHON_CLIENT_PREALLOCATE", "unset")
    monkeypatch.delenv("XLA_PYTHON_CLIENT_PREALLOCATE")  # restored after the test
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        cfg = compose("config", overrides=["hydra/launcher=submitit_local"], return_hydra_config=True)
    before = HydraConfig.instance().cfg
    HydraConfig.instance().set_config(cfg)
    try:
        affinity = os.sched_getaffinity(0)
        assert share_machine() is None
        assert os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] == "false"
        assert os.sched_getaffinity(0) == affinity
    finally:
        HydraConfig.instance().cfg = before
