"""Checkpoint and resume of chunked runs, skipping complete results, and divergence."""

import json
import os
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from vrmpo import saved_policy, train
from vrmpo.checkpoint import DIRECTORY, Checkpoints
from vrmpo.config import ConfigError
from vrmpo.results import INCOMPLETE_FILE, METRICS_FILE, RUN_FILE, Stopped

QUIET = {"echo": lambda line: None}
OFF_POLICY = ("env=pendulum", "budget.env_steps=240", "algo.epoch_steps=60", "algo.num_envs=2", "algo.start_steps=20",
              "algo.minibatch=16", "algo.memory=500", "algo.eval_episodes=2", "num_seeds=2")
CASES = {
    "vrmpo": ("algo=vrmpo", "num_seeds=3", "sweep.p=[1.5,3]", "budget.trajectories=240"),
    "reinforce": ("algo=reinforce", "num_seeds=2", "budget.trajectories=30"),
    "page_pg": ("algo=page_pg", "num_seeds=2", "budget.trajectories=240"),  # its coins draw from the carried keys
    # a replay memory, env states and target networks in the state (TD3/DDPG share its loop)
    "vrmpo_ac": (*OFF_POLICY, "algo=vrmpo", "algo.inner_steps=2", "sweep.p=[1.5,2]"),
}


def _interrupted_after(chunks: int):
    """An echo that stops the run (as Ctrl-C would) after ``chunks`` progress lines."""
    lines = []

    def echo(line):
        lines.append(line)
        if sum(ln.lstrip().startswith(("iteration", "epoch")) for ln in lines) == chunks:
            raise KeyboardInterrupt

    return echo, lines


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c == "vrmpo_ac" else c
                                  for c in CASES])  # Algorithm 3's compiles take 70 s
def test_a_resumed_run_writes_the_uninterrupted_csv(case, run_config, tmp_path):
    overrides = (*CASES[case], "checkpoint.chunks=4", "checkpoint.every=1")
    train.run(run_config(*overrides), tmp_path / "whole", **QUIET)
    echo, lines = _interrupted_after(3)
    with pytest.raises(KeyboardInterrupt):
        train.run(run_config(*overrides), tmp_path / "cut", echo=echo)
    assert not (tmp_path / "cut" / METRICS_FILE).exists()
    saved = list((tmp_path / "cut" / DIRECTORY).glob("*/2"))  # after chunks 1 and 2; max_to_keep=1
    assert len(saved) == 1, list((tmp_path / "cut").rglob("*"))
    lines = []
    train.run(run_config(*overrides, "resume=true"), tmp_path / "cut", echo=lines.append)
    assert any("resuming from" in ln and "after chunk 2/4" in ln for ln in lines)
    assert sum(ln.lstrip().startswith(("iteration", "epoch")) for ln in lines) == 2  # chunks 3 and 4 only
    whole = (tmp_path / "whole" / METRICS_FILE).read_bytes()
    assert (tmp_path / "cut" / METRICS_FILE).read_bytes() == whole
    assert not (tmp_path / "cut" / DIRECTORY).exists() or not any((tmp_path / "cut" / DIRECTORY).iterdir())


def test_resume_skips_a_complete_result_and_finds_it_by_config_not_by_directory(run_config, tmp_path):
    overrides = ("algo=mpo", "num_seeds=2", "budget.trajectories=40")
    first = train.run(run_config(*overrides), tmp_path / "sweep" / "3", **QUIET)
    csv = tmp_path / "sweep" / "3" / METRICS_FILE
    stamp = os.stat(csv).st_mtime_ns
    lines = []
    again = train.run(run_config(*overrides, "resume=true"), tmp_path / "sweep" / "0", echo=lines.append,
                      root=tmp_path / "sweep")
    skipped = f"short_corridor/mpo: skipped, the complete results of this config are in {csv.parent} (resume=true)"
    assert lines == [skipped]
    assert os.stat(csv).st_mtime_ns == stamp and not (tmp_path / "sweep" / "0" / METRICS_FILE).exists()
    pd.testing.assert_frame_equal(again, pd.read_csv(csv))
    pd.testing.assert_frame_equal(first, again, check_dtype=False, rtol=1e-6)
    # Any other value is another config: trained afresh. checkpoint.every and resume are not part of it.
    record = json.loads((tmp_path / "sweep" / "3" / RUN_FILE).read_text())
    assert record["key"] == run_config(*overrides, "checkpoint.every=0", "resume=true").key
    assert run_config(*overrides, "seed=1").key != record["key"]
    assert run_config(*overrides, "checkpoint.chunks=3").key != record["key"]
    lines = []
    train.run(run_config(*overrides, "seed=1", "resume=true"), tmp_path / "sweep" / "1", echo=lines.append,
              root=tmp_path / "sweep")
    assert (tmp_path / "sweep" / "1" / METRICS_FILE).exists() and "skipped" not in lines[0]


def test_a_checkpoint_of_another_shape_is_refused(run_config, tmp_path):
    echo, _ = _interrupted_after(2)
    with pytest.raises(KeyboardInterrupt):
        train.run(run_config("algo=vrmpo", "num_seeds=2", "checkpoint.every=1"), tmp_path, echo=echo)
    (saved,) = (tmp_path / DIRECTORY).iterdir()
    other = run_config("algo=vrmpo", "num_seeds=3", "checkpoint.every=1", "resume=true")
    (tmp_path / DIRECTORY / saved.name).rename(tmp_path / DIRECTORY / other.key[:16])
    with pytest.raises(ConfigError, match="checkpoint at .* is not this config's; delete it or set resume=false"):
        train.run(other, tmp_path, **QUIET)


def test_divergence_stops_those_runs_marks_their_rows_and_names_them(run_config, tmp_path):
    """Large p with a huge lr: those runs stop at the epoch whose J (or parameters) went non-finite, the
    others run to the end, and the summary line and run.json name the stopped ones."""
    lines = []
    frame = train.run(run_config("algo=vrmpo", "num_seeds=2", "sweep.p=[1.5,8]", "sweep.lr=[0.001,1000]",
                                 "budget.trajectories=200"), tmp_path, echo=lines.append)
    runs = frame.groupby(["p", "lr", "seed"]).agg(status=("status", "unique"), rows=("iteration", "size"),
                                                  last=("iteration", "max"))
    assert runs.status.map(len).eq(1).all()  # one status per run
    big = runs.index.get_level_values("lr") > 1
    assert (runs[big].status.str[0] == "diverged").all() and (runs[~big].status.str[0] == "ok").all()
    per_epoch = run_config("algo=vrmpo").static().steps_per_epoch
    assert (runs[~big].rows == 30).all() and (runs[big].last < 30).all()
    assert (runs[big].last % per_epoch == 0).all()  # a diverged run keeps its rows up to that epoch's end
    stopped = frame[frame.status == "diverged"]
    final_epoch = stopped.iteration > stopped.groupby(["p", "lr", "seed"]).iteration.transform("max") - per_epoch
    assert np.isfinite(stopped[~final_epoch].value_exact).all()  # non-finite only in the epoch where it stopped
    assert (~np.isfinite(stopped[final_epoch].value_exact)).groupby(stopped.seed[final_epoch]).any().all()
    assert "4 diverged and stopped (seed 0, p 1.5, lr 1000, iteration" in lines[-1]
    record = json.loads((tmp_path / RUN_FILE).read_text())
    assert sorted((r["seed"], r["p"]) for r in record["diverged"]) == [(0, 1.5), (0, 8.0), (1, 1.5), (1, 8.0)]
    assert pd.read_csv(tmp_path / METRICS_FILE).status.value_counts().to_dict() == frame.status.value_counts(
    ).to_dict()
    saved = saved_policy.load(tmp_path / saved_policy.POLICY_FILE)  # diverged members kept, marked, finite
    assert ((saved.diverged > 0) == (saved.lr > 1)).all() and len(saved) == 8
    assert all(np.isfinite(leaf).all() for leaf in saved.leaves if leaf.dtype.kind == "f")


def test_a_grid_whose_every_run_diverges_stops_early(run_config, tmp_path):
    lines = []
    frame = train.run(run_config("algo=mpo", "num_seeds=2", "algo.lr=1000", "budget.trajectories=200"), tmp_path,
                      echo=lines.append)
    assert set(frame.status) == {"diverged"} and frame.iteration.max() < 20
    assert any("every run has diverged; stopping after chunk 1/20" in ln for ln in lines)
    assert json.loads((tmp_path / RUN_FILE).read_text())["timing"]["chunks_run"] == 1


def _failing_save(monkeypatch, error: BaseException, at_call: int):
    """Makes the ``at_call``-th checkpoint save raise ``error``, as a full disk would."""
    save, calls = Checkpoints.save, []

    def failing(self, *args):
        calls.append(1)
        if len(calls) == at_call:
            raise error
        return save(self, *args)

    monkeypatch.setattr(Checkpoints, "save", failing)


def test_a_failed_save_keeps_the_last_checkpoint_and_the_rows_so_far_and_resume_completes(run_config, tmp_path,
                                                                                          monkeypatch):
    overrides = ("algo=vrmpo", "num_seeds=2", "budget.trajectories=240", "checkpoint.chunks=4", "checkpoint.every=1")
    whole = train.run(run_config(*overrides), tmp_path / "whole", **QUIET)
    _failing_save(monkeypatch, OSError(28, "No space left on device"), at_call=2)
    cut = tmp_path / "cut"
    with pytest.raises(Stopped) as stopped:
        train.run(run_config(*overrides), cut, **QUIET)
    message = str(stopped.value)
    assert "\n" not in message
    assert message.startswith("short_corridor/vrmpo: OSError: [Errno 28] No space left on device, in chunk 2/4; "
                              f"the rows of 4/7 epochs are in {cut / INCOMPLETE_FILE}; the last checkpoint "
                              f"(after chunk 1/4) is in {cut / DIRECTORY}"), message
    assert message.endswith("run the same command with resume=true to go on")
    assert not (cut / METRICS_FILE).exists() and not (cut / RUN_FILE).exists()
    rows = pd.read_csv(cut / INCOMPLETE_FILE)
    expected = pd.read_csv(tmp_path / "whole" / METRICS_FILE)
    pd.testing.assert_frame_equal(rows, expected[expected.iteration <= rows.iteration.max()].reset_index(drop=True))
    assert rows.iteration.max() == whole.iteration.max() * 4 // 7
    monkeypatch.undo()
    lines = []
    train.run(run_config(*overrides, "resume=true"), cut, echo=lines.append)
    assert any("after chunk 1/4" in ln for ln in lines)
    assert (cut / METRICS_FILE).read_bytes() == (tmp_path / "whole" / METRICS_FILE).read_bytes()
    assert not (cut / INCOMPLETE_FILE).exists()


# vrmpo-train in a subprocess whose checkpoint saves fail from the third on (in-process, Hydra's logging would
# keep pytest's captured stream)
FAILING_CLI = """import sys
from vrmpo import checkpoint, cli
save, calls = checkpoint.Checkpoints.save, []
def failing(self, *args):
    calls.append(1)
    if len(calls) == 3:
        raise {error}
    return save(self, *args)
checkpoint.Checkpoints.save = failing
sys.argv[0] = "vrmpo-train"
cli.main()
"""


@pytest.mark.parametrize(("error", "status", "line"), [
    ("OSError(28, 'No space left on device')", 1,
     (r"vrmpo-train: error: short_corridor/mpo: OSError: \[Errno 28\] No space left on device, in chunk 3/4; the "
      r"rows of 60/80 epochs are in .*metrics.incomplete.csv; the last checkpoint \(after chunk 2/4\) is in .*; "
      r"run the same command with resume=true to go on")),
    ("KeyboardInterrupt()", 130,
     r"vrmpo-train: interrupted; run the same command with resume=true to go on")])
def test_vrmpo_train_ends_a_failed_or_interrupted_run_with_one_line(error, status, line, tmp_path):
    args = ["algo=mpo", "num_seeds=2", "budget.trajectories=80", "checkpoint.chunks=4", "checkpoint.every=1",
            f"hydra.run.dir={tmp_path}"]
    res = subprocess.run([sys.executable, "-c", FAILING_CLI.format(error=error), *args], check=False,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == status, res.stderr
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and re.fullmatch(line, err[0]), err
    assert "stopped in chunk 3/4" in res.stdout
    assert (tmp_path / INCOMPLETE_FILE).is_file() and list((tmp_path / DIRECTORY).glob("*/2"))
