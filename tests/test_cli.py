"""vrmpo-train as a user runs it: defaults, overrides, multirun, --help, bad input, a killed run."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

CLI = [sys.executable, "-m", "vrmpo.cli"]
SMALL = ["num_seeds=2", "budget.trajectories=40"]


def cli(*args, cwd, timeout=300):
    return subprocess.run([*CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          check=False)


def test_run_writes_csv_config_and_summary(tmp_path):
    out = tmp_path / "run"
    res = cli("env=short_corridor", "algo=vrmpo", "algo.mirror.p=1.5", "algo.lr=0.002", "seed=4",
              *SMALL, f"hydra.run.dir={out}", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    frame = pd.read_csv(out / "metrics.csv")
    assert set(frame.seed) == {4, 5} and set(frame.p.round(3)) == {1.5} and set(frame.lr.round(6)) == {0.002}
    assert (out / ".hydra" / "config.yaml").is_file()
    last = res.stdout.strip().splitlines()[-1]
    assert "short_corridor/vrmpo" in last and "metrics.csv" in last


def test_multirun(tmp_path):
    sweep = tmp_path / "sweep"
    res = cli("-m", "algo=mpo,vrmpo", "algo.mirror.p=1.5,2,3", "seed=0,1", "num_seeds=1",
              "budget.trajectories=32", f"hydra.sweep.dir={sweep}", cwd=tmp_path, timeout=900)
    assert res.returncode == 0, res.stderr
    files = sorted(sweep.rglob("metrics.csv"))
    assert len(files) == 12
    rows = pd.concat(pd.read_csv(f) for f in files)
    assert len(rows.groupby(["algo", "p", "seed"])) == 12


def test_help_lists_groups_and_options(tmp_path):
    res = cli("--help", cwd=tmp_path)
    assert res.returncode == 0
    for line in ["algo: mpo, reinforce, vpg, vrmpo", "algo/estimator: monte_carlo, recursive, running_mean",
                 "algo/mirror: euclidean, lp", "env: acrobot, cartpole, mountain_car, short_corridor"]:
        assert line in res.stdout


BAD = [
    (["env=atari"], "env=atari is unknown; choose from acrobot, cartpole, mountain_car, short_corridor"),
    (["algo=ppo"], "algo=ppo is unknown; choose from mpo, reinforce, vpg, vrmpo"),
    (["algo.mirror.p=1"], "algo.mirror.p must be > 1.0"),
    (["algo.mirror.p=0.5"], "algo.mirror.p must be > 1.0"),
    (["algo.lr=0"], "algo.lr must be > 0.0"),
    (["algo.lr=-0.1"], "algo.lr must be > 0.0"),
    (["num_seeds=0"], "num_seeds must be >= 1"),
    (["algo.mirror.p=abc"], "algo.mirror.p must be a number, got 'abc'"),
    (["sweep.p=[2,1]"], "sweep.p[1] must be > 1.0"),
    (["algo/mirror=euclidean", "sweep.p=[1.5]"], "sweep.p needs algo/mirror=lp"),
]


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_without_traceback_or_csv(args, message, tmp_path):
    res = cli(*args, f"hydra.run.dir={tmp_path / 'out'}", cwd=tmp_path)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("vrmpo-train: error: ") and message in lines[0], lines[0]
    assert "Traceback" not in res.stderr + res.stdout
    assert not list(tmp_path.rglob("*.csv"))


def test_killed_run_leaves_no_csv(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([*CLI, "algo=vpg", "num_seeds=64", "budget.trajectories=20000",
                             f"hydra.run.dir={out}"], cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("compiling")
    time.sleep(2.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert (out / ".hydra").is_dir()
    assert not [p.name for p in Path(out).rglob("*") if "metrics" in p.name or p.suffix == ".tmp"]


def test_bad_policy_width_is_one_line(tmp_path):
    res = cli("env=cartpole", "env.policy.hidden=[200,abc]", f"hydra.run.dir={tmp_path / 'out'}", cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        "vrmpo-train: error: env.policy: hidden must be a list of positive integers, got [200, 'abc']"]
    assert not list(tmp_path.rglob("*.csv"))
