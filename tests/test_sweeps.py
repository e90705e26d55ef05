"""Sweeps a lab can leave running: a sweep killed with SIGKILL and rerun equals an uninterrupted one, and
the same config and seed give byte-identical CSVs in two processes."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

CLI = [sys.executable, "-m", "vrmpo.cli"]
# 3 jobs of about 2,000 iterations each, checkpointed after every chunk
SWEEP = ["-m", "algo=mpo", "seed=0,2,4", "num_seeds=2", "budget.trajectories=2000", "checkpoint.every=1",
         "resume=true"]


def _results(sweep: Path) -> dict[str, bytes]:
    """Each complete job's CSV bytes, by its config key."""
    out = {}
    for record in sweep.glob("*/run.json"):
        out[json.loads(record.read_text())["key"]] = (record.parent / "metrics.csv").read_bytes()
    return out


def _checkpoints(sweep: Path) -> list[Path]:
    """The saved steps (orbax renames each into place when complete); [] while one is being replaced."""
    try:
        return [p for p in sweep.glob(".checkpoints/*/*") if p.name.isdigit()]
    except FileNotFoundError:
        return []


def _midway(sweep: Path) -> bool:
    done = _results(sweep)
    others = [p for p in _checkpoints(sweep) if not any(key.startswith(p.parent.name) for key in done)]
    return len(done) == 1 and bool(others)


def test_a_sweep_killed_with_sigkill_and_rerun_equals_an_uninterrupted_one(tmp_path):
    whole = subprocess.run([*CLI, *SWEEP, f"hydra.sweep.dir={tmp_path / 'whole'}"], capture_output=True, text=True,
                           timeout=600, check=False)
    assert whole.returncode == 0, whole.stderr
    expected = _results(tmp_path / "whole")
    assert len(expected) == 3

    cut = tmp_path / "cut"
    proc = subprocess.Popen([*CLI, *SWEEP, f"hydra.sweep.dir={cut}"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 300
    # the first job is complete and the second has a checkpoint (not the first's, which lives until its
    # run.json is written): kill the whole process group there
    while not _midway(cut) and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the sweep finished before it could be killed midway"
    assert len(_results(cut)) == 1
    assert all((job / "run.json").is_file() for job in cut.glob("[0-9]*") if (job / "metrics.csv").is_file())

    rerun = subprocess.run([*CLI, *SWEEP, f"hydra.sweep.dir={cut}"], capture_output=True, text=True, timeout=600,
                           check=False)
    assert rerun.returncode == 0, rerun.stderr
    assert rerun.stdout.count("skipped, the complete results of this config are in") == 1
    assert rerun.stdout.count("  resuming from") == 1
    assert _results(cut) == expected  # byte for byte
    assert not _checkpoints(cut)


@pytest.mark.parametrize("overrides", [
    pytest.param(("algo=vrmpo", "sweep.p=[1.5,3]", "budget.trajectories=200"), id="vrmpo"),
    pytest.param(("env=pendulum", "algo=vrmpo", "budget.env_steps=240", "algo.epoch_steps=60", "algo.num_envs=2",
                  "algo.start_steps=20", "algo.minibatch=16", "algo.memory=500", "algo.inner_steps=2",
                  "algo.eval_episodes=2"), id="vrmpo_ac", marks=pytest.mark.slow),  # 60 s of compiles
])
def test_the_same_config_gives_byte_identical_csvs_in_two_processes(overrides, tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}  # compile afresh in each process
    for name in ("a", "b"):
        res = subprocess.run([*CLI, *overrides, "num_seeds=2", f"hydra.run.dir={tmp_path / name}"], env=env,
                             capture_output=True, text=True, timeout=600, check=False)
        assert res.returncode == 0, res.stderr
    assert (tmp_path / "a" / "metrics.csv").read_bytes() == (tmp_path / "b" / "metrics.csv").read_bytes()


def test_a_job_whose_runs_all_diverge_does_not_stop_the_sweep(tmp_path):
    sweep = tmp_path / "sweep"
    res = subprocess.run([*CLI, "-m", "algo=mpo", "algo.lr=1000,0.001", "num_seeds=2", "budget.trajectories=40",
                          f"hydra.sweep.dir={sweep}"], capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr
    status = {job.name: set(pd.read_csv(job / "metrics.csv").status) for job in sweep.glob("[0-9]")}
    assert status == {"0": {"diverged"}, "1": {"ok"}}
    assert "every run has diverged; stopping" in res.stdout and "2 diverged and stopped (seed 0" in res.stdout
