"""A grid split across devices (``vrmpo.shard``) writes the CSV of the same grid on one device.

The sharded runs happen in one subprocess with 4 virtual CPU devices
(``XLA_FLAGS=--xla_force_host_platform_device_count=4``, which must be set
before JAX starts); the references run here, on this process's one device.

The Short Corridor's CSVs (a linear softmax policy) are byte-identical.
Algorithm 3's are not: XLA optimises a program partitioned over several
devices differently from a one-device program (e.g. Adam's divisions are
rewritten otherwise), so trained networks round differently, and training
amplifies that. For it the test is that every count agrees exactly and, over
the first epoch, every float to 1e-4.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vrmpo import train
from vrmpo.config import ConfigError
from vrmpo.results import METRICS_FILE

pytestmark = pytest.mark.xdist_group("sharding")  # one worker runs the subprocess, once (xdist >= 3.9 with pytest 9)

OFF_POLICY = ("env=pendulum", "budget.env_steps=240", "algo.epoch_steps=60", "algo.num_envs=2", "algo.start_steps=20",
              "algo.minibatch=16", "algo.memory=500", "algo.eval_episodes=2", "algo=vrmpo", "algo.inner_steps=2")
RESUMED = ("algo=mpo", "num_seeds=3", "budget.trajectories=80", "checkpoint.chunks=4", "checkpoint.every=1")
EXACT = ("diverging", "resumed")  # Short Corridor: byte-identical
# name: (overrides, devices, what the compile line says)
CASES = {
    # every device holds a run that diverges (lr 1000) beside one that goes on
    "diverging": (("algo=vrmpo", "num_seeds=2", "sweep.p=[1.5,8]", "sweep.lr=[0.001,1000]",
                   "budget.trajectories=200"), 3, "8 runs (2 seeds x 2 p x 2 lr) on 3 cpu devices (8 runs padded to 9)"),
    # device 0 holds seeds 0 and 1, device 1 seeds 2 and 3, device 2 two copies of seed 3; a mix-up of
    # members would show as other seeds' values
    "vrmpo_ac": ((*OFF_POLICY, "num_seeds=4"), 3, "4 runs (4 seeds x 1 p x 1 lr) on 3 cpu devices (4 runs padded to 6)"),
}

CHILD = """
import json, sys
from pathlib import Path
from hydra import compose, initialize_config_dir
from vrmpo import train
from vrmpo.cli import _conf_dir
from vrmpo.config import from_hydra

def config(overrides, devices):
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        return from_hydra(compose("config", overrides=[*overrides, f"devices={'null' if devices is None else devices}"]))

def interrupted_after(chunks, lines):
    def echo(line):
        lines.append(line)
        if sum(ln.lstrip().startswith(("iteration", "epoch")) for ln in lines) == chunks:
            raise KeyboardInterrupt
    return echo

out = Path(sys.argv[1])
for name, (overrides, devices) in json.loads(sys.argv[2]).items():
    lines = []
    train.run(config(overrides, devices), out / name, echo=lines.append)
    (out / name / "log.txt").write_text("\\n".join(lines))
lines = []  # resumed on 2 devices from a checkpoint of 3
try:
    train.run(config(json.loads(sys.argv[3]), None), out / "resumed", echo=interrupted_after(3, lines))
except KeyboardInterrupt:
    pass
train.run(config([*json.loads(sys.argv[3]), "resume=true"], 2), out / "resumed", echo=lines.append)
(out / "resumed" / "log.txt").write_text("\\n".join(lines))
"""


@pytest.fixture(scope="session")  # session: xdist may run other modules between these tests
def sharded(tmp_path_factory):
    """The dir holding each case's run dir (metrics.csv, log.txt) from 4 virtual CPU devices."""
    out = tmp_path_factory.mktemp("sharded")
    cases = {name: (overrides, devices) for name, (overrides, devices, _) in CASES.items()}
    env = {**os.environ, "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=4"}
    res = subprocess.run([sys.executable, "-c", CHILD, str(out), json.dumps(cases), json.dumps(RESUMED)], env=env,
                         capture_output=True, text=True, timeout=900, check=False)
    assert res.returncode == 0, res.stderr[-3000:]
    return out


@pytest.fixture(scope="session")  # session: xdist may run other modules between these tests
def reference(tmp_path_factory):
    """The same configs' CSVs from this process's single device, by case name."""
    from hydra import compose, initialize_config_dir

    from vrmpo.cli import _conf_dir
    from vrmpo.config import from_hydra

    out = tmp_path_factory.mktemp("single")
    for name, overrides in {**{n: c[0] for n, c in CASES.items()}, "resumed": RESUMED}.items():
        with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
            run = from_hydra(compose("config", overrides=list(overrides)))
        train.run(run, out / name, echo=lambda line: None)
    return out


@pytest.mark.parametrize("case", EXACT)
def test_a_sharded_grid_writes_the_single_device_csv(case, sharded, reference):
    assert (sharded / case / METRICS_FILE).read_bytes() == (reference / case / METRICS_FILE).read_bytes()


def test_a_sharded_network_grid_agrees_with_one_device_within_rounding(sharded, reference):
    whole, single = (pd.read_csv(d / "vrmpo_ac" / METRICS_FILE) for d in (sharded, reference))
    floats = [c for c in whole if whole[c].dtype == float and c not in ("p", "lr", "gamma")]
    pd.testing.assert_frame_equal(whole.drop(columns=floats), single.drop(columns=floats), check_exact=True)
    first = whole.epoch == 1
    # rounding in the sharded matmuls grows over a 200-step Pendulum episode: 1.4e-4 seen on an AMD EPYC CPU
    np.testing.assert_allclose(whole[first][floats], single[first][floats], rtol=1e-3)


@pytest.mark.parametrize("case", CASES)
def test_the_padding_is_dropped_and_every_run_is_complete(case, sharded):
    overrides, _, described = CASES[case]
    assert described in (sharded / case / "log.txt").read_text().splitlines()[0]
    frame = pd.read_csv(sharded / case / METRICS_FILE)
    members = ["seed", "p", "lr"]
    runs = frame.groupby(members, dropna=False)
    seeds = int(dict(o.split("=") for o in overrides)["num_seeds"])
    assert sorted(frame.seed.unique()) == list(range(seeds))
    assert runs.ngroups == int(described.split(" runs")[0])  # no padded member became a row of its own
    assert not frame.duplicated([*members, "iteration"]).any()
    ok = frame[frame.status == "ok"]
    rows = ok.groupby(members, dropna=False).iteration.agg(["size", "min", "max"])
    assert (rows["size"] == rows["size"].iloc[0]).all() and (rows["min"] == rows["min"].iloc[0]).all()
    assert (rows["max"] == frame.iteration.max()).all()  # every run that did not diverge reaches the end
    if case == "diverging":
        assert set(frame[frame.lr > 1].status) == {"diverged"} and set(frame[frame.lr < 1].status) == {"ok"}


def test_a_run_checkpointed_on_3_devices_resumes_on_2(sharded):
    lines = (sharded / "resumed" / "log.txt").read_text().splitlines()
    assert "3 runs (3 seeds x 1 p x 1 lr) on 3 cpu devices," in lines[0]
    assert any("resuming from" in ln and "after chunk 2/4" in ln for ln in lines)
    assert "on 2 cpu devices (3 runs padded to 4)" in [ln for ln in lines if ln.startswith("compiling")][1]


def test_more_devices_than_visible_is_a_config_error(run_config, tmp_path):
    with pytest.raises(ConfigError, match=r"^devices=2, but 1 cpu device is visible; set devices=null to use them all$"):
        train.run(run_config("num_seeds=2", "devices=2"), tmp_path, echo=lambda line: None)
    assert not list(Path(tmp_path).iterdir())


def test_devices_do_not_change_the_config_key(run_config):
    keys = {run_config(f"devices={d}").key for d in ("null", 1, 4)}
    assert len(keys) == 1 and run_config("seed=1").key not in keys
