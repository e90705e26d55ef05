"""vrmpo-train as a user runs it: defaults, overrides, multirun, --help, bad input, a killed run."""

import importlib.metadata
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

import vrmpo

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
    assert "(budget.trajectories=40 rounded down to 32: whole epochs of 32)" in res.stdout.splitlines()[0]
    assert "(std over runs)" in last
    lines = res.stdout.splitlines()
    assert lines[1].startswith("  compiled in ") and lines[2].startswith("  iteration ")
    assert all(re.search(r", [\d.]+s, ETA \d+s$", ln) for ln in lines if ln.startswith("  iteration"))
    logged = [ln.split("] ", 1)[1] for ln in (out / "vrmpo-train.log").read_text().splitlines()]
    assert logged == res.stdout.strip("\n").splitlines()  # the log file holds what the run printed
    made = json.loads((out / "run.json").read_text())["provenance"]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True,
                          check=True).stdout.strip()
    from_checkout = Path(vrmpo.__file__).resolve().parent == Path(__file__).resolve().parents[1] / "vrmpo"
    assert made["version"] == importlib.metadata.version("vrmpo")
    assert made["commit"] == (head if from_checkout else None)  # an installed wheel has no commit to name
    assert made["backend"] == "cpu" and made["devices"] == ["cpu"] and made["jax"] == importlib.metadata.version("jax")


@pytest.mark.parametrize(("args", "line"), [
    (["algo=mpo,vrmpo", "seed=0,1"], "seed=0,1 with num_seeds=8 gives jobs overlapping seeds (0-7 and 1-8)"),
    (["+experiment=figure2", "seed=0,3"], "seed=0,3 with num_seeds=5 gives jobs overlapping seeds (0-4 and 3-7)")])
def test_a_multirun_whose_jobs_share_seeds_is_refused_before_anything_runs(args, line, tmp_path):
    """num_seeds from the config's default, or from a preset, as the jobs would compose it."""
    res = cli("-m", *args, f"hydra.sweep.dir={tmp_path / 'sweep'}", cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.startswith(f"vrmpo-train: error: {line}; seed is the first of")
    assert len(res.stderr.splitlines()) == 1 and not (tmp_path / "sweep").exists()


@pytest.mark.parametrize("command", ["vrmpo-train", "vrmpo-report", "vrmpo-eval"])
def test_version(command, tmp_path):
    module = {"vrmpo-train": "vrmpo.cli", "vrmpo-report": "vrmpo.report", "vrmpo-eval": "vrmpo.evaluate"}[command]
    code = f"import sys; sys.argv[0] = {command!r}; from {module} import main; main()"
    res = subprocess.run([sys.executable, "-c", code, "--version"], capture_output=True, text=True, check=False,
                         cwd=tmp_path)
    assert res.returncode == 0 and res.stdout.strip() == f"{command} {importlib.metadata.version('vrmpo')}"


def test_multirun(tmp_path):
    sweep = tmp_path / "sweep"
    res = cli("-m", "algo=mpo,vrmpo", "algo.mirror.p=1.5,3", "seed=0,1", "num_seeds=1",
              "budget.trajectories=32", f"hydra.sweep.dir={sweep}", cwd=tmp_path, timeout=900)
    assert res.returncode == 0, res.stderr
    files = sorted(sweep.rglob("metrics.csv"))
    assert len(files) == 8
    rows = pd.concat(pd.read_csv(f) for f in files)
    assert len(rows.groupby(["algo", "p", "seed"])) == 8


def test_help_lists_groups_and_options(tmp_path):
    res = cli("--help", cwd=tmp_path)
    assert res.returncode == 0
    for line in [("algo: ddpg, hapg, mpo, page_pg, ppo, reinforce, srvr_pg, storm_pg, svrpg, td3, trpo, vpg, vrmpo, "
                 "vrmpo_ac, vrmpo_traj"),
                 "algo/estimator: hapg, monte_carlo, page_pg, recursive, running_mean, srvr_pg, storm_pg, svrpg",
                 "algo/mirror: euclidean, lp", "svrpg      SVRPG (Papini et al. 2018, eq. 31)",
                 "env: acrobot, cartpole, halfcheetah, hopper, inverted_double_pendulum, inverted_pendulum, mountain_car, pendulum, random_mdp, reacher, short_corridor, walker2d",
                 "vrmpo_traj  recursive estimator, Algorithm 2", "vrmpo_ac    Algorithm 3",
                 "vrmpo      the form follows the env", "td3        TD3", "ppo        PPO"]:
        assert line in res.stdout, line


BAD = [  # more in tests/test_bad_input.py, the bad-input battery
    (["algo=storm_pg", "algo.estimator.beta=1.5"], "algo.estimator.beta must be in [0.0, 1.0], got 1.5"),
    (["diagnostics=3"], "diagnostics must be true or false, got 3"),
    (["algo=page_pg", "algo.estimator.refresh_prob=0"], "algo.estimator.refresh_prob must be in (0.0, 1.0], got 0.0"),
    (["env=hopper", "env.backend=physx"], ("env.backend='physx' is unknown; choose from generalized, gymnasium, mjx, "
                                          "positional, spring")),
    (["env=pendulum", "algo.form=tabular"], ("algo.form='tabular' is unknown; choose from actor_critic, auto, "
                                            "deterministic, on_policy, trajectory")),
    (["env=pendulum", "algo.num_envs=3"], "algo.epoch_steps=5000 must be a multiple of algo.num_envs=3"),
    (["env=pendulum", "budget.env_steps=100"], "budget.env_steps=100 is below one epoch of algo.epoch_steps=5000"),
    (["env=pendulum", "algo.kappa=1"], "algo.kappa must be in (0.0, 1.0), got 1.0"),
    (["env=pendulum", "algo.actor_loss=ppo"], "algo.actor_loss='ppo' is unknown; choose from likelihood, literal, reparam"),
    (["algo.mirror.p=0.5"], "algo.mirror.p must be > 1.0"),
    (["algo.lr=-0.1"], "algo.lr must be > 0.0"),
    (["sweep.p=[2,1]"], "sweep.p[1] must be > 1.0"),
    (["algo.step_size=big"], "algo.step_size='big' is unknown; choose from fixed, normalised"),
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


def rows(root):
    key = ["env", "p", "lr", "seed", "iteration"]
    return pd.concat(pd.read_csv(f) for f in sorted(Path(root).rglob("metrics.csv"))).sort_values(key).reset_index(
        drop=True)


def test_figure2_preset_gives_the_same_rows_as_a_plain_multirun(tmp_path):
    """The preset vmaps seeds x p in one job per (env, lr); one job per run must agree row for row."""
    small = ["env=cartpole", "algo.lr=0.04", "budget.trajectories=12"]
    grid = cli("+experiment=figure2", *small, "sweep.p=[1.5,3]", "num_seeds=2", f"hydra.sweep.dir={tmp_path / 'g'}",
               cwd=tmp_path)
    assert grid.returncode == 0, grid.stderr
    assert grid.stdout.count("compiling") == 1 and "4 runs (2 seeds x 2 p x 1 lr)" in grid.stdout
    single = cli("+experiment=figure2", *small, "sweep.p=null", "num_seeds=1", "algo.mirror.p=1.5,3", "seed=0,1",
                 f"hydra.sweep.dir={tmp_path / 's'}", cwd=tmp_path)
    assert single.returncode == 0, single.stderr
    assert single.stdout.count("compiling") == 4
    a, b = rows(tmp_path / "g"), rows(tmp_path / "s")
    assert len(a) == 4 * 12 and set(a.step_size) == {"normalised"} and set(a.gamma) == {0.99}
    pd.testing.assert_frame_equal(a, b)


def test_figure2_preset_covers_the_papers_grid(tmp_path):
    res = cli("+experiment=figure2", "--cfg", "hydra", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "env: cartpole,acrobot,mountain_car" in res.stdout
    assert "algo.lr: 0.01,0.02,0.04,0.08,0.1" in res.stdout
    job = cli("+experiment=figure2", "--cfg", "job", cwd=tmp_path)
    for line in ["num_seeds: 5", "trajectories: 200", "name: mpo", "step_size: normalised", "gamma: 0.99"]:
        assert line in job.stdout, line
    p_values = job.stdout.split("sweep:")[1].split("lr:")[0]
    assert [float(v) for v in p_values.replace("p:", "").replace("-", " ").split()] == [
        1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 3.0, 4.0, 5.0]


def test_joblib_launcher_runs_jobs_in_parallel_on_their_own_cores(tmp_path):
    args = ["-m", "env=cartpole", "algo=mpo", "seed=0,1", "num_seeds=1", "budget.trajectories=16"]
    par = cli(*args, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={tmp_path / 'par'}",
              cwd=tmp_path)
    assert par.returncode == 0, par.stderr
    seq = cli(*args, f"hydra.sweep.dir={tmp_path / 'seq'}", cwd=tmp_path)
    assert seq.returncode == 0, seq.stderr
    pd.testing.assert_frame_equal(rows(tmp_path / "par"), rows(tmp_path / "seq"))
    pinned = [ln for ln in par.stdout.splitlines() if ln.startswith("joblib worker")]
    assert len(pinned) == 2, par.stdout
    if len(os.sched_getaffinity(0)) >= 2:  # two workers, two disjoint slices of the cores
        cores = [set(ln.split("CPU cores ")[1].split("]")[0].strip("[").split(", ")) for ln in pinned]
        assert not cores[0] & cores[1], pinned


def test_report_reads_a_training_run(tmp_path):
    res = cli("env=cartpole", "algo=mpo", "num_seeds=2", "sweep.lr=[0.001,0.002]", "budget.trajectories=20",
              f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rep = subprocess.run([sys.executable, "-c", "from vrmpo.report import main; main()", str(tmp_path / "run"),
                          "--out", str(tmp_path / "rep")], capture_output=True, text=True, check=False)
    assert rep.returncode == 0, rep.stderr
    for name in ["summary.md", "summary.tex", "summary.csv", "best.md", "curves.png"]:
        assert (tmp_path / "rep" / name).stat().st_size > 0, name
    summary = pd.read_csv(tmp_path / "rep" / "summary.csv")
    assert len(summary) == 2 and set(summary.seeds) == {2}


MJX_SMOKE = ["budget.env_steps=40", "algo.epoch_steps=20", "algo.num_envs=2", "algo.start_steps=10",
             "algo.minibatch=8", "algo.memory=100", "algo.eval_episodes=2", "algo.inner_steps=1", "num_seeds=2"]


def test_mjx_vrmpo_is_algorithm_3(tmp_path):
    """`vrmpo-train env=inverted_pendulum algo=vrmpo` (tiny budget): the actor-critic form, MJX, the CSV says so.
    (InvertedPendulum compiles in a fraction of Hopper's time on the CPU; tests/test_mjx.py covers Hopper's env.)"""
    out = tmp_path / "run"
    res = cli("env=inverted_pendulum", "algo=vrmpo", "algo.mirror.p=1.5", *MJX_SMOKE, f"hydra.run.dir={out}",
              cwd=tmp_path, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "(actor_critic form; backend mjx)" in res.stdout
    assert res.stdout.count("  epoch ") == 2 and "warp" not in res.stdout
    frame = pd.read_csv(out / "metrics.csv")
    assert len(frame) == 2 * 2 and set(frame.seed) == {0, 1}
    assert frame[["env", "backend", "algo", "form"]].drop_duplicates().values.tolist() == [
        ["inverted_pendulum", "mjx", "vrmpo", "actor_critic"]]
    assert set(frame.p.round(3)) == {1.5} and set(frame.lr.round(6)) == {0.004}
    assert frame.env_steps.tolist() == [20, 40, 20, 40]
    for column in ("eval_return_mean", "eval_length_mean", "critic_loss", "q_mean"):
        assert np.isfinite(frame[column]).all(), column
    assert (np.isfinite(frame.train_return_mean) == (frame.train_episodes > 0)).all()  # NaN: no episode ended
    rep = subprocess.run([sys.executable, "-c", "from vrmpo.report import main; main()", str(out), "--out",
                          str(tmp_path / "rep"), "--metric", "eval_return_mean", "--x", "env_steps"],
                         capture_output=True, text=True, check=False)
    assert rep.returncode == 0, rep.stderr
    summary = pd.read_csv(tmp_path / "rep" / "summary.csv")
    assert len(summary) == 1 and summary.seeds.item() == 2 and summary.form.item() == "actor_critic"
    assert (frame.eval_length_mean <= 1000).all()


def test_vrmpo_picks_its_form_by_the_env_and_matches_the_named_forms(tmp_path):
    def job(*args):
        res = cli(*args, "--cfg", "job", "--resolve", cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        return yaml.safe_load(res.stdout)["algo"]

    auto, ac = job("env=hopper", "algo=vrmpo"), job("env=hopper", "algo=vrmpo_ac")
    shared = set(ac) - {"name", "form"}
    assert {k: auto[k] for k in shared} == {k: ac[k] for k in shared}
    discrete, traj = job("env=cartpole", "algo=vrmpo"), job("env=cartpole", "algo=vrmpo_traj")
    shared = set(traj) - {"name", "form"}
    assert {k: discrete[k] for k in shared} == {k: traj[k] for k in shared}
    generalized = cli("env=inverted_pendulum", "env.backend=generalized", "--cfg", "job", cwd=tmp_path)
    assert "backend: generalized" in generalized.stdout


def test_trajectory_form_by_name_on_a_discrete_env(tmp_path):
    out = tmp_path / "run"
    res = cli("env=short_corridor", "algo=vrmpo_traj", *SMALL, f"hydra.run.dir={out}", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    frame = pd.read_csv(out / "metrics.csv")
    assert frame[["algo", "form", "backend"]].drop_duplicates().values.tolist() == [
        ["vrmpo_traj", "trajectory", "jax"]]
