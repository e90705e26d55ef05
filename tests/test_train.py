"""The shared loop: presets, the vmapped grid against lone runs, the CSV schema, learning."""

import io
import re
import sys

import jax
import numpy as np
import pandas as pd
import pytest

from vrmpo import train
from vrmpo.envs.short_corridor import OPTIMAL_VALUE

ALGOS = ["vpg", "reinforce", "mpo", "vrmpo"]
HARD_START = "env.policy.init_theta=[-1.4722,1.4722]"  # p_right = 0.05, v = -82
QUIET = {"echo": lambda line: None}


@pytest.mark.parametrize("algo", ALGOS)
def test_each_preset_composes_and_runs(algo, run_config, tmp_path):
    run = run_config(f"algo={algo}", "num_seeds=2", "budget.trajectories=48")
    frame = train.run(run, tmp_path, **QUIET)
    static = run.static()
    assert len(frame) == 2 * static.epochs * static.steps_per_epoch
    assert {"env", "algo", "estimator", "gradient", "mirror", "p", "lr", "seed", "iteration",
            "trajectories", "env_steps", "return_mean", "value_exact"} <= set(frame.columns)
    assert frame.algo.unique().tolist() == [algo]
    assert np.isfinite(frame[["return_mean", "value_exact"]].to_numpy()).all()
    assert frame.trajectories.max() <= 48
    on_disk = pd.read_csv(tmp_path / "metrics.csv")
    pd.testing.assert_frame_equal(on_disk, frame, check_dtype=False, rtol=1e-6)


PEERS = ["svrpg", "srvr_pg", "hapg", "storm_pg", "page_pg"]


@pytest.mark.parametrize("algo", PEERS)
def test_each_peer_preset_runs_and_counts_its_trajectories(algo, run_config, tmp_path):
    run = run_config(f"algo={algo}", "num_seeds=2", "budget.trajectories=96", "algo.mirror.p=1.5")
    frame = train.run(run, tmp_path, **QUIET)
    assert frame.estimator.unique().tolist() == [algo] and frame.mirror.unique().tolist() == ["lp"]
    assert np.isfinite(frame[["return_mean", "value_exact"]].to_numpy()).all()
    per_iteration = frame.groupby("seed").trajectories.diff().fillna(frame.trajectories).to_numpy()
    first = frame.iteration.to_numpy() % run.static().steps_per_epoch == 1  # each epoch's big batch
    assert (per_iteration[first] == 16).all()
    # PAGE-PG's inner steps are a big batch (16) or a small one (4) by its coin; the others' are small
    assert set(per_iteration[~first]) == ({4, 16} if algo == "page_pg" else {4})


@pytest.mark.parametrize("algo, extra", [("vpg", ()), ("reinforce", ()), ("mpo", ("sweep.p=[1.5,3]",)),
                                         ("vrmpo", ("sweep.p=[1.5,3]",)), ("vrmpo_traj", ("sweep.p=[1.5,3]",)),
                                         *((peer, ("sweep.p=[1.5,3]",)) for peer in PEERS),
                                         ("vrmpo", ("sweep.p=[1.5,3]", "algo.epoch_output=uniform"))])
def test_lone_seed_equals_its_member_of_the_vmapped_grid(algo, extra, run_config, tmp_path):
    grid = train.run(run_config(f"algo={algo}", "num_seeds=5", "budget.trajectories=120", *extra),
                     tmp_path / "grid", **QUIET)
    p = ["algo.mirror.p=3"] if extra else []
    alone = train.run(run_config(f"algo={algo}", "seed=3", "num_seeds=1", "budget.trajectories=120", *p,
                                 *extra[1:]), tmp_path / "alone", **QUIET)
    member = grid[(grid.seed == 3) & (grid.p == (3.0 if extra else 2.0))].reset_index(drop=True)
    # The sampled episodes are identical; J(theta) agrees to float32 rounding of batched kernels.
    np.testing.assert_array_equal(member.return_mean, alone.return_mean)
    np.testing.assert_array_equal(member.env_steps, alone.env_steps)
    np.testing.assert_allclose(member.value_exact, alone.value_exact, rtol=1e-5)


EPOCH_ALGOS = {  # tiny Pendulum runs of 2 epochs; Algorithm 3's is test_vrmpo_ac.py's
    "td3": ("algo=td3",),
    "ddpg": ("algo=ddpg",),
    "ppo": ("algo=ppo", "algo.rollout_steps=30", "algo.hidden=[16]", "algo.value_minibatches=2",
            "algo.update.minibatches=2"),
    "trpo": ("algo=trpo", "algo.rollout_steps=30", "algo.hidden=[16]", "algo.value_minibatches=2"),
}


@pytest.mark.parametrize("algo", [pytest.param(a, marks=pytest.mark.slow) if a in ("ddpg", "trpo") else a
                                  for a in EPOCH_ALGOS])  # ddpg, trpo: td3's and ppo's loops, 35 s each
def test_lone_seed_equals_its_member_of_the_vmapped_grid_for_the_epoch_forms(algo, run_config, tmp_path):
    base = ("env=pendulum", "budget.env_steps=120", "algo.epoch_steps=60", "algo.num_envs=2",
            "algo.eval_episodes=2", *(() if algo in ("ppo", "trpo") else (
                "algo.start_steps=20", "algo.minibatch=16", "algo.memory=500")), *EPOCH_ALGOS[algo])
    grid = train.run(run_config(*base, "num_seeds=3"), tmp_path / "grid", **QUIET)
    alone = train.run(run_config(*base, "seed=1", "num_seeds=1"), tmp_path / "alone", **QUIET)
    member = grid[grid.seed == 1].reset_index(drop=True)
    assert len(member) == len(alone) == 2 and set(grid.status) == {"ok"}
    for column in alone:
        if pd.api.types.is_numeric_dtype(alone[column]):  # equal up to the rounding of batched kernels
            np.testing.assert_allclose(member[column], alone[column], rtol=1e-4, atol=1e-6, err_msg=column)
        else:
            assert member[column].tolist() == alone[column].tolist(), column


def test_counts_are_cumulative_samples(run_config, tmp_path):
    run = run_config("algo=vrmpo", "num_seeds=1", "budget.trajectories=100", "algo.big_batch=10",
                     "algo.batch=3", "algo.inner_steps=2")
    frame = train.run(run, tmp_path, **QUIET)
    assert frame.trajectories.tolist()[:6] == [10, 13, 16, 26, 29, 32]  # N1, then N2 per inner step
    assert frame.trajectories.max() == 96  # 6 whole epochs of 16 fit in the budget of 100
    steps = frame.env_steps.to_numpy()
    assert (np.diff(steps) > 0).all()
    lengths = frame.length_mean.to_numpy() * np.diff(np.concatenate([[0], frame.trajectories]))
    np.testing.assert_allclose(steps, np.cumsum(lengths), rtol=1e-6)


def test_sweep_grid_is_one_program(run_config):
    run = run_config("algo=mpo", "num_seeds=3", "sweep.p=[1.5,2,3]", "sweep.lr=[0.0001,0.0003]",
                     "budget.trajectories=20")
    grid = train.make_grid(run)
    assert len(grid) == 18
    program, static = train.build(run)
    out = jax.jit(jax.vmap(program.train))(grid.keys(), grid.hparams())
    assert out["return_mean"].shape == (18, static.epochs * static.steps_per_epoch)
    assert sorted(set(zip(grid.p.tolist(), grid.lr.tolist()))) == sorted(
        (p, lr) for p in np.float32([1.5, 2, 3]).tolist() for lr in np.float32([1e-4, 3e-4]).tolist())


@pytest.mark.parametrize("algo", ["reinforce", "vrmpo"])
def test_learns_from_the_hard_start(algo, run_config, tmp_path):
    frame = train.run(run_config(f"algo={algo}", HARD_START, "num_seeds=4", "budget.trajectories=1000"),
                      tmp_path, **QUIET)
    first = frame[frame.iteration == 1].value_exact.mean()
    last = frame[frame.iteration == frame.iteration.max()].value_exact.mean()
    assert first < -80
    assert last > -16, last  # within a few steps of the optimum, -11.657
    assert last <= OPTIMAL_VALUE + 1e-4


def test_uniform_epoch_output_changes_the_iterates(run_config, tmp_path):
    base = ("algo=vrmpo", "num_seeds=1", "budget.trajectories=200", HARD_START)
    last = train.run(run_config(*base), tmp_path / "a", **QUIET)
    uniform = train.run(run_config(*base, "algo.epoch_output=uniform"), tmp_path / "b", **QUIET)
    np.testing.assert_array_equal(last.value_exact[:5], uniform.value_exact[:5])  # same first epoch
    assert not np.allclose(last.value_exact, uniform.value_exact)


@pytest.mark.parametrize("env", ["cartpole", "acrobot", "mountain_car"])
@pytest.mark.parametrize("algo", ALGOS)
def test_every_algo_runs_on_classic_control(env, algo, run_config, tmp_path):
    run = run_config(f"env={env}", f"algo={algo}", "num_seeds=2", "budget.trajectories=32")
    frame = train.run(run, tmp_path, **QUIET)
    assert "value_exact" not in frame  # no closed form off the Short Corridor
    assert np.isfinite(frame.return_mean).all()
    assert (frame.length_mean <= run.env.horizon).all()
    assert set(frame.gamma) == {0.99}


def test_a_run_in_chunks_equals_the_vmapped_lone_runs(run_config, tmp_path):
    """10 epochs in chunks of 4, 4 and 2 (the last one padded) give the lone runs' rows, one progress line
    per chunk."""
    run = run_config("env=cartpole", "algo=vrmpo", "num_seeds=2", "sweep.p=[1.5,3]", "budget.trajectories=320",
                     "env.policy.hidden=[16]", "checkpoint.chunks=3")
    lines = []
    frame = train.run(run, tmp_path, echo=lines.append)
    program, static = train.build(run)
    assert static.epochs == 10 and train.chunking(10, 3) == (4, 3)
    grid = train.make_grid(run)
    alone = jax.jit(jax.vmap(program.train))(grid.keys(), grid.hparams())
    np.testing.assert_array_equal(frame.env_steps, np.cumsum(alone["steps"], axis=1).reshape(-1))
    np.testing.assert_allclose(frame.return_mean, np.asarray(alone["return_mean"]).reshape(-1))
    progress = [ln.lstrip() for ln in lines if ln.lstrip().startswith("iteration")]
    assert [ln.split(" (")[0] for ln in progress] == ["iteration 20/50", "iteration 40/50", "iteration 50/50"]
    assert f"{int(frame.env_steps.groupby([frame.seed, frame.p]).max().sum()):,}" in progress[-1]


def test_progress_lines_are_printed(run_config, tmp_path):
    lines = []
    train.run(run_config("algo=mpo", "num_seeds=2", "budget.trajectories=400"), tmp_path, echo=lines.append)
    progress = [ln for ln in lines if ln.lstrip().startswith("iteration")]
    assert len(progress) == 20
    assert progress[-1].lstrip().startswith("iteration 400/400 (100%)")
    assert "env steps" in progress[-1] and "latest return" in progress[-1]


def test_cartpole_defaults_are_the_tuned_ones(run_config):
    mpo = run_config("env=cartpole", "algo=mpo").algo
    assert (mpo.step_size, mpo.lr, mpo.big_batch) == ("normalised", 0.002, 1)
    assert run_config("env=cartpole", "algo=vrmpo").algo.step_size == "normalised"
    corridor = run_config("algo=mpo").algo  # no tuned file: the algo's own defaults
    assert (corridor.step_size, corridor.lr) == ("fixed", 0.0003)
    assert run_config("env=cartpole", "algo=mpo", "algo.lr=0.01").algo.lr == 0.01  # the command line wins


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["mpo", "vrmpo"])
def test_defaults_learn_cartpole(algo, run_config, tmp_path):
    """Far above the uniform policy's ~22 within 1000 trajectories (4 seeds)."""
    frame = train.run(run_config("env=cartpole", f"algo={algo}", "num_seeds=4", "budget.trajectories=1000"),
                      tmp_path, **QUIET)
    first = frame[frame.trajectories <= 60].return_mean.mean()
    last = frame[frame.trajectories > 800].return_mean.mean()
    assert first < 40, first
    assert last > 100, last


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("terminal", [True, False])
def test_a_progress_bar_shows_on_a_terminal_only(terminal, run_config, tmp_path, monkeypatch):
    err = _Terminal() if terminal else io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    train.run(run_config("algo=mpo", "num_seeds=2", "budget.trajectories=400", "checkpoint.chunks=5"), tmp_path,
              echo=lambda line: None)
    shown = err.getvalue()
    if terminal:
        assert "mpo:" in shown and re.search(r"[1-5]/5 \[[\d:]+<[\d:]+, +[\d.]+(chunk/s|s/chunk)\]", shown), shown
    else:
        assert shown == ""
