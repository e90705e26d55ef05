"""Every file in scripts/ as its users run it, so a change in the package cannot silently break one: --help
of each Python script, the smallest real call of each benchmark and report (tiny budgets, into tmp_path),
the CPU experiment scripts end to end with tiny Hydra overrides, for the GPU-only shell scripts their syntax
and the options they pass to scripts/*.py, and wheelhouse.sh's argument checks. table2.py and
sample_complexity.py run end to end in test_baselines.py and test_sample_complexity.py."""

import functools
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).parents[1]
SCRIPTS = ROOT / "scripts"
# the venv's vrmpo-train, vrmpo-report and python for the shell scripts, also when pytest runs unactivated
ENV = os.environ | {"PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}

# each Python script's main options, which its usage line must name
MAIN_OPTIONS = {
    "bench_checkpoint.py": ["--seeds", "--env-steps", "--memory"],
    "bench_gpu.py": ["--env", "--num-envs", "--seeds", "--algos", "--parts", "--iterations", "--out"],
    "bench_gymnasium.py": ["--env", "--envs", "--steps", "--repeats", "--no-mjx", "--out"],
    "bench_grid.py": ["--env", "--algo", "--trajectories", "--repeats"],
    "bench_mjx.py": ["--env", "--num-envs", "--iterations", "--out"],
    "bench_ppo_peer.py": ["--seeds", "--env-steps", "--num-envs", "--evals", "--only", "--out"],
    "bench_td3_peer.py": ["--cleanrl", "--seeds", "--env-steps", "--start-steps", "--out"],
    "bench_rollout.py": ["--env", "--trajectories", "--iterations", "--repeats"],
    "bench_shard.py": ["--out", "--devices", "--env", "--trajectories", "--repeats"],
    "cartpole_gymnasium.py": ["--out", "--episodes", "--trajectories"],
    "figure1_report.py": ["RUNS_DIR", "OUT_DIR"],
    "figure2_report.py": ["RUNS_DIR", "OUT_DIR"],
    "sample_complexity.py": ["--env", "--estimators", "--eps", "--cap0", "--seeds", "--out"],
    "table2.py": ["--envs", "--algos", "--env-steps", "--seeds", "--override", "--out", "--env-backend",
                 "--report-only"],
}
CPU_SHELL = ["algorithm3_cpu.sh", "baselines_cpu.sh", "cartpole_defaults.sh", "figure1.sh", "figure2.sh",
             "hopper_video.sh", "table2_cpu.sh"]  # table2_cpu.sh runs in test_gymnasium_mujoco.py
GPU_SHELL = ["gpu_bench.sh", "gpu_smoke.sh", "shard_gpu.sh", "table2_gpu.sh"]
NETWORK_SHELL = ["wheelhouse.sh"]  # downloads every pinned wheel: only its argument handling runs here


def run(*cmd, timeout=600, **env):
    """stdout of ``cmd`` run from the repository root, as the scripts' usage lines do; fails on an error."""
    res = subprocess.run([str(c) for c in cmd], cwd=ROOT, env=ENV | env, capture_output=True, text=True,
                         timeout=timeout, check=False)
    assert res.returncode == 0, f"{cmd}\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res.stdout


def python(name, *args, **env):
    return run(sys.executable, SCRIPTS / name, *args, **env)


def shell(name, *args):
    return run("bash", SCRIPTS / name, *args)


@functools.cache
def usage(name: str) -> str:
    """The usage paragraph of ``scripts/<name> --help``: argparse's own list of every option."""
    return python(name, "--help").split("\n\n")[0]


def options(name: str) -> set[str]:
    return set(re.findall(r"(?<![\w-])--[a-z][\w-]*", usage(name)))


def number(pattern: str, text: str) -> float:
    """The number that ``pattern``'s group matches in ``text``."""
    found = re.search(pattern, text)
    assert found, (pattern, text)
    return float(found.group(1).replace(",", ""))


def test_every_script_is_covered_here():
    assert sorted(MAIN_OPTIONS) == sorted(p.name for p in SCRIPTS.glob("*.py"))
    assert sorted(CPU_SHELL + GPU_SHELL + NETWORK_SHELL) == sorted(p.name for p in SCRIPTS.glob("*.sh"))


@pytest.mark.parametrize("name", sorted(MAIN_OPTIONS))
def test_help_names_the_main_options(name):
    text = usage(name)
    assert text.startswith(f"usage: {name} ")
    for option in MAIN_OPTIONS[name]:
        assert re.search(rf"(?<![\w-]){option}(?![\w-])", text), option


@pytest.mark.slow
def test_bench_checkpoint_times_the_saves_and_finds_the_csvs_identical(tmp_path):
    # the smallest budget above the random warm-up, algo.start_steps=10000, which the script keeps
    out = python("bench_checkpoint.py", "--seeds", "1", "--env-steps", "10010", "--memory", "1000",
                 TMPDIR=str(tmp_path))  # where its run dirs go
    assert "budget.env_steps=10010 algo.epoch_steps=1001 algo.memory=1000" in out
    assert np.isfinite(number(r"per save: (-?[\d.]+)s", out))
    assert number(r"one checkpoint on disk: ([\d.]+) MiB for 1 seeds x 1,000 transitions", out) > 0
    assert "CSV byte-identical with and without checkpoints: True" in out
    assert not list(tmp_path.iterdir())  # and removed


def test_bench_grid_times_the_grid_against_the_24_runs_one_by_one():
    out = python("bench_grid.py", "--algo", "mpo", "--trajectories", "4", "--repeats", "1")
    assert "env=short_corridor, algo=mpo, 4 trajectories per run" in out
    assert "repeat 0: grid compile" in out and "| 24 sequential: compile" in out
    assert number(r"speed-up ([\d.]+)x overall", out) > 0


@pytest.mark.slow
def test_bench_rollout_rates_raw_stepping_rollouts_and_each_trainer():
    # 5 iterations of 2 trajectories: one VRMPO epoch (its big batch N and 4 inner steps of N)
    out = python("bench_rollout.py", "--trajectories", "2", "--iterations", "5", "--repeats", "1")
    assert number(r"raw gymnax step \(random actions, auto-reset\): ([\d,]+) steps/s", out) > 0
    assert number(r"\(([\d.]+) real steps per episode\)", out) > 1
    for algo in ("reinforce", "mpo", "vrmpo"):
        assert number(rf"train {algo} *: ([\d,]+) steps/s = ", out) > 0


@pytest.mark.xdist_group("figure2_job")  # one worker: test_figure2_sh loads this compile from the cache
def test_bench_shard_on_one_device_writes_csv_and_table(tmp_path):
    python("bench_shard.py", "--out", tmp_path, "--devices", "1", "--trajectories", "4", "--repeats", "1")
    frame = pd.read_csv(tmp_path / "bench_shard.csv")
    assert list(frame.columns) == ["devices", "repeat", "padded_runs", "compile_s", "run_s", "wall_s",
                                   "runs_identical_to_1_device", "final_return_mean"]
    [row] = frame.itertuples()
    assert (row.devices, row.padded_runs, row.runs_identical_to_1_device) == (1, 65, "65/65")
    assert row.final_return_mean >= 1  # CartPole pays 1 a step
    table = (tmp_path / "bench_shard.md").read_text()
    assert "--devices 1 --env cartpole --lr 0.04 --trajectories 4 --repeats 1`" in table
    assert re.search(r"^\|\s+1 \|\s+65 \|", table, re.MULTILINE)
    assert (tmp_path / "runs" / "1" / "0" / "metrics.csv").is_file()


# bench_mjx and bench_gpu on gymnax Pendulum: their code is env-agnostic, and an MJX task costs ~75 s more
# each on CPU (tracing brax's pipeline); MJX runs here in bench_ppo_peer and algorithm3_cpu.sh.
@pytest.mark.xdist_group("pendulum_vrmpo")  # one worker: bench_gpu loads this vrmpo compile from the cache
def test_bench_mjx_writes_its_table_and_json(tmp_path):
    python("bench_mjx.py", "--env", "pendulum", "--num-envs", "1", "--iterations", "2", "--raw-steps", "10",
           "--out", tmp_path)
    [row] = json.loads((tmp_path / "bench_mjx.json").read_text())
    assert (row["env"], row["num_envs"], row["seeds"]) == ("pendulum", 1, 1)
    assert all(np.isfinite(row[k]) and row[k] > 0 for k in ("raw_steps_per_s", "train_steps_per_s", "ratio"))
    lines = (tmp_path / "bench_mjx.md").read_text().splitlines()
    assert len(lines) == 3 and lines[2].startswith(f"| {row['device']} | pendulum | 1 x 1 | ")


@pytest.mark.xdist_group("pendulum_vrmpo")
def test_bench_gpu_times_raw_stepping_and_our_off_and_on_policy_programs(tmp_path):
    # --updates 4 / --inner-steps 4 = 1 learn call: bench_mjx's vrmpo program
    python("bench_gpu.py", "--env", "pendulum", "--num-envs", "1", "--seeds", "1", "--iterations", "2",
           "--updates", "4", "--raw-steps", "10", "--algos", "vrmpo", "ppo", "--rollout-steps", "4",
           "--minibatches", "2", "--epochs", "1", "--parts", "raw", "ours", "--out", tmp_path)
    rows = [json.loads(line) for line in (tmp_path / "bench.jsonl").read_text().splitlines()]
    assert [(r["part"], r["algo"], r["seeds"]) for r in rows] == [("raw", "raw", 1), ("ours", "vrmpo", 1),
                                                                  ("ours", "ppo", 1)]
    assert all(np.isfinite(r["env_steps_per_s"]) and r["env_steps_per_s"] > 0 for r in rows)
    assert "algo.updates=1" in rows[1]["overrides"] and "algo.update.minibatches=2" in rows[2]["overrides"]
    text = (tmp_path / "bench.md").read_text()
    assert "- vrmpo x 1 seeds: " in text and "- ppo x 1 seeds: " in text


def test_bench_gymnasium_times_every_stepper_at_every_size(tmp_path):
    python("bench_gymnasium.py", "--env", "inverted_pendulum", "--envs", "1", "3", "--steps", "60", "--repeats", "1",
           "--no-mjx", "--out", tmp_path)
    frame = pd.read_csv(tmp_path / "bench.csv")
    assert frame.envs.tolist() == [1, 3] and frame.batch_steps.tolist() == [60, 20]
    for column in ("gymnasium", "loop", "ours"):
        assert (np.isfinite(frame[column]) & (frame[column] > 0)).all(), column
    np.testing.assert_allclose(frame.ours_vs_gymnasium, frame.gymnasium / frame.ours - 1)
    text = (tmp_path / "bench.md").read_text()
    assert text.startswith("# env.backend=gymnasium speed: InvertedPendulum-v5") and "CPU cores" in text


@pytest.mark.slow
def test_bench_ppo_peer_runs_brax_and_ours_through_a_checkpoint_save(tmp_path):
    # 6 evaluations = 6 epochs in 6 chunks, so our run saves a checkpoint after chunk 5 (checkpoint.every=5)
    tiny = ("--seeds 1 --env-steps 96 --num-envs 4 --rollout-steps 4 --minibatches 2 --epochs 1 --hidden 8 "
            "--evals 6 --eval-episodes 1")
    out = python("bench_ppo_peer.py", *tiny.split(), "--out", tmp_path)
    assert "6 epochs of 16 env steps (1 iterations of 16) each, in 6 chunks" in out
    returns = pd.read_csv(tmp_path / "returns.csv")
    assert list(returns.columns) == ["impl", "seed", "env_steps", "eval_return"]
    steps = {impl: sorted(g.env_steps) for impl, g in returns.groupby("impl")}
    assert steps == {"brax": list(range(0, 97, 16)), "ours": list(range(16, 97, 16))}  # brax's 1st: at 0
    assert np.isfinite(returns.eval_return).all()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["budget"] == 96 and [r["impl"] for r in summary["results"]] == ["brax", "ours"]
    table = (tmp_path / "summary.md").read_text()
    assert "\n| brax | 1 | 96 | " in table and "\n| ours | 1 | 96 | " in table
    assert (tmp_path / "ours" / "metrics.csv").is_file()


def markdown_rows(text: str) -> list[list[str]]:
    """The cells of a Markdown table's body rows."""
    rows = [line for line in text.splitlines() if line.startswith("|")][2:]
    return [[cell.strip() for cell in row.strip("|").split("|")] for row in rows]


@pytest.mark.slow
def test_figure1_sh_and_its_report(tmp_path):
    shell("figure1.sh", tmp_path / "runs", tmp_path / "out", "num_seeds=2", "budget.trajectories=32")
    out = tmp_path / "out"
    lrs = pd.read_csv(out / "lr_selection.csv")
    assert list(lrs.columns) == ["start", "algo", "lr", "auc", "selected"]
    assert len(lrs) == 2 * (3 + 4 + 4 + 4)  # every (start, algo, lr) of the script's grids
    chosen = lrs[lrs.selected]
    assert len(chosen) == 8 and np.isfinite(chosen.auc).all()
    table = (out / "table.md").read_text()
    assert table.startswith("Short Corridor, 2 seeds, budget 32 trajectories per run.")
    rows = markdown_rows(table)
    algos = ("vpg", "reinforce", "mpo", "vrmpo")
    assert [r[:2] for r in rows] == [[start, algo] for start in ("paper", "hard") for algo in algos]
    at_0 = [float(r[4]) for r in rows]  # the hard start's override reached its runs
    assert all(-13 < v < -11 for v in at_0[:4]) and all(v < -80 for v in at_0[4:])
    assert (out / "figure1.png").stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.xdist_group("figure2_job")
def test_figure2_sh_and_its_report(tmp_path):
    # one (env, lr) job per step: step 1's is bench_shard's
    shell("figure2.sh", tmp_path / "runs", tmp_path / "out", "env=cartpole", "algo.lr=0.04",
          "budget.trajectories=4")
    out = tmp_path / "out"
    per_p = pd.read_csv(out / "best_lr_per_p_normalised.csv")
    assert set(per_p.env) == {"cartpole"} and np.isfinite(per_p.final_mean).all()
    np.testing.assert_allclose(per_p.p, [1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2, 3, 4, 5])
    best = pd.read_csv(out / "best_p.csv")
    assert list(best.step_size) == ["normalised", "fixed"] and set(best.env) == {"cartpole"}
    assert "16 of 16 rows identical in every column" in (out / "multirun_check.md").read_text()
    assert "- Budget: 4 trajectories per run" in (out / "README.md").read_text()
    assert min((out / png).stat().st_size for png in ("figure2.png", "figure2_fixed_step.png")) > 10_000


@pytest.mark.slow
def test_cartpole_defaults_sh(tmp_path):
    runs, out = tmp_path / "runs", tmp_path / "out"
    shell("cartpole_defaults.sh", runs, out, "num_seeds=2", "budget.trajectories=32")
    for algo in ("mpo", "vrmpo", "reinforce"):  # the overrides won over the script's 8 seeds x 2000
        frame = pd.read_csv(runs / algo / "metrics.csv")
        assert (sorted(frame.seed.unique()), frame.trajectories.max()) == ([0, 1], 32), algo
    summary = pd.read_csv(out / "summary.csv")
    assert sorted(summary.algo) == ["mpo", "reinforce", "vrmpo"] and set(summary.seeds) == {2}
    assert np.isfinite(summary.final_mean).all()
    readme = (out / "README.md").read_text()
    assert "budget.trajectories=2000 num_seeds=2 budget.trajectories=32`" in readme  # the command as run
    assert (out / "curves.png").stat().st_size > 10_000


@pytest.mark.slow
def test_hopper_video_sh_trains_plays_again_and_renders(tmp_path):
    out = shell("hopper_video.sh", tmp_path, "num_seeds=1", "env.horizon=30", "budget.env_steps=40",
                "algo.epoch_steps=20", "algo.rollout_steps=20", "algo.update.minibatches=2",
                "algo.value_minibatches=2", "algo.eval_episodes=2")
    assert "(the keys of the run's last evaluation)" in out and "hopper_video.sh:" in out
    last = pd.read_csv(tmp_path / "run" / "metrics.csv").eval_return_mean.iloc[-1]
    np.testing.assert_allclose(pd.read_csv(tmp_path / "run" / "eval.csv")["return"].mean(), last, rtol=1e-6)
    frames = iio.imread(tmp_path / "hopper.gif", index=None)
    assert frames.shape == (number(r"(\d+) frames at 25 fps", out), 240, 320, 3)


@pytest.mark.slow
def test_cartpole_gymnasium_plays_one_policy_in_both_envs(tmp_path):
    python("cartpole_gymnasium.py", "--out", tmp_path, "--episodes", "3", "--trajectories", "64")
    evals = {b: pd.read_csv(tmp_path / f"eval_{b}" / "eval.csv") for b in ("gymnax", "gymnasium")}
    assert {b: (set(e.backend), len(e)) for b, e in evals.items()} == {"gymnax": ({"gymnax"}, 24),
                                                                       "gymnasium": ({"gymnasium"}, 24)}
    assert "`vrmpo-train env=cartpole budget.trajectories=64`" in (tmp_path / "README.md").read_text()
    assert "| gymnasium |" in (tmp_path / "compare.md").read_text()


@pytest.mark.slow
def test_algorithm3_cpu_sh(tmp_path):
    tiny = ("num_seeds=1 budget.env_steps=40 algo.epoch_steps=20 algo.start_steps=8 algo.minibatch=8 "
            "algo.memory=100 algo.inner_steps=1 algo.eval_episodes=1 env.horizon=20")
    shell("algorithm3_cpu.sh", tmp_path, *tiny.split())
    for env, ps in (("pendulum", [1.5, 2.0, 3.0]), ("inverted_pendulum", None)):
        frame = pd.read_csv(tmp_path / env / "metrics.csv")
        assert sorted(frame.epoch.unique()) == [1, 2] and frame.env_steps.max() == 40, env
        assert ps is None or sorted(frame.p.unique()) == ps
        assert np.isfinite(frame.eval_return_mean).all() and set(frame.eval_length_mean) <= {*range(1, 21)}
        assert np.isfinite(pd.read_csv(tmp_path / env / "summary.csv").final_mean).all()
        assert f"-> {tmp_path / 'runs' / env / 'metrics.csv'}" in (tmp_path / f"{env}.log").read_text()


@pytest.mark.slow
def test_baselines_cpu_sh_passes_table2_args_through(tmp_path):
    table2 = ["--env-steps", "200", "--seeds", "1", "--algos", "ppo"]
    for item in ("algo.epoch_steps=100", "algo.eval_episodes=1", "ppo:algo.rollout_steps=50",
                 "ppo:algo.update.minibatches=2", "ppo:algo.value_minibatches=2", "ppo:algo.hidden=[16]"):
        table2 += ["--override", item]
    # PPO 1 env x 20 steps and TRPO 4 envs x 20 per update: 80-step epochs for both
    out = shell("baselines_cpu.sh", tmp_path, "num_seeds=1", "budget.env_steps=160", "algo.epoch_steps=80",
                "algo.rollout_steps=20", "algo.eval_episodes=1", "algo.hidden=[16]", "--", *table2)
    for algo in ("ppo", "trpo"):
        frame = pd.read_csv(tmp_path / "cartpole" / algo / "metrics.csv")
        assert sorted(frame.epoch.unique()) == [1, 2] and frame.env_steps.max() == 160, algo
        report = pd.read_csv(tmp_path / "cartpole" / algo / "report" / "summary.csv")
        assert np.isfinite(report.final_mean).all()
    table = (tmp_path / "pendulum" / "table2.md").read_text().splitlines()
    assert table[0] == "| env | ppo |" and "| pendulum | 200 x 1 |" in table
    cell = pd.read_csv(tmp_path / "pendulum" / "runs" / "pendulum_ppo_seeds0-0" / "metrics.csv")
    assert sorted(cell.epoch.unique()) == [1, 2]
    assert re.search(r"^total \d+ s$", out, re.MULTILINE)


def invocations(text: str):
    """(script, its long options) for each scripts/*.py call in a shell script, the arrays it passes expanded,
    and ("vrmpo.cli", its overrides) for each vrmpo-train call."""
    arrays = dict(re.findall(r"^\s*(\w+)=\((.*?)\)", text, re.MULTILINE | re.DOTALL))
    code = [line for line in text.replace("\\\n", " ").splitlines() if not line.lstrip().startswith("#")]
    for line in code:
        for script, rest in re.findall(r"scripts/(\w+\.py)(.*)", line):
            rest = re.split(r"[|;>]|&&", rest)[0]
            rest = " ".join([rest, *(arrays[name] for name in re.findall(r"\$\{(\w+)\[@\]\}", rest))])
            yield script, re.findall(r"(?<![\w-])--[a-z][\w-]*", rest)
        for rest in re.findall(r"-m vrmpo\.cli (.*)", line):
            overrides = shlex.split(re.split(r"[|;>]|&&", rest)[0])
            yield "vrmpo.cli", [o for o in overrides if not o.startswith("hydra.")]


@pytest.mark.parametrize("name", GPU_SHELL)
def test_gpu_script_parses_and_passes_only_options_its_scripts_accept(name, run_config):
    run("bash", "-n", SCRIPTS / name)
    calls = list(invocations((SCRIPTS / name).read_text()))
    assert calls, "no scripts/*.py call found"
    for script, args in calls:
        if script == "vrmpo.cli":
            run_config(*args)  # composes and validates, as vrmpo-train would
        else:
            assert (SCRIPTS / script).is_file(), script
            assert set(args) <= options(script), (script, set(args) - options(script))


def test_wheelhouse_sh_refuses_bad_arguments_before_fetching_anything(tmp_path):
    run("bash", "-n", SCRIPTS / "wheelhouse.sh")
    usage_line = "usage: scripts/wheelhouse.sh DIR [--python X.Y] [--extras a,b] [--platform TAG]"
    wheels = tmp_path / "wheels"
    # no DIR; an unknown option; --python without its X.Y
    for args, status in (((), 1), ((wheels, "--cuda"), 2), ((wheels, "--python"), 1)):
        res = subprocess.run(["bash", SCRIPTS / "wheelhouse.sh", *args], cwd=ROOT, env=ENV,
                             capture_output=True, text=True, timeout=60, check=False)
        assert res.returncode == status and usage_line in res.stderr, (args, res.stderr)
    assert not wheels.exists()
