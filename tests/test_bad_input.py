"""The bad-input battery: the installed ``vrmpo-train`` fed bad input exits with status 2 and
exactly one line on stderr, ``vrmpo-train: error: ...``, naming the key and what is allowed; there is
no traceback and no metrics.csv anywhere. (tests/test_cli.py keeps a few more algorithm-specific keys.)

The inner-step rule (``vrmpo.config.INNER_STEP_ESTIMATORS``): algo.inner_steps = m - 1. Algorithm 2's
variance-reduced estimators (recursive, svrpg, srvr_pg, hapg, page_pg) correct G only at inner steps,
so they need m - 1 >= 1; with 0 each iteration is a fresh big batch and the run is plain big-batch
mirror descent. VPG, REINFORCE and MPO (one batch per iteration) and single-loop STORM-PG take 0.
Algorithm 3 (vrmpo_ac) needs m - 1 >= 1 too: its critics take m - 1 steps per iteration.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vrmpo.config import INNER_STEP_ESTIMATORS, ConfigError
from vrmpo.estimators import ESTIMATORS

VRMPO_TRAIN = str(Path(sys.executable).with_name("vrmpo-train"))  # the installed console script
# Appended unless a case sets the key: should a bad input be accepted, its run is over in seconds.
TINY = ("num_seeds=1", "budget.trajectories=32", "budget.env_steps=5000")
ENVS = ("acrobot, cartpole, halfcheetah, hopper, inverted_double_pendulum, inverted_pendulum, mountain_car, "
        "pendulum, random_mdp, reacher, short_corridor, walker2d")
ALGOS = "ddpg, hapg, mpo, page_pg, ppo, reinforce, srvr_pg, storm_pg, svrpg, td3, trpo, vpg, vrmpo, vrmpo_ac, vrmpo_traj"
E = re.escape

# (id, overrides ({tmp}: the test's tmp dir, which holds a regular file "file"), regexes the line must match)
CASES = [
    # unknown group options and keys (Hydra's errors, folded into one line by vrmpo.cli)
    ("unknown-env", ["env=atari"], [E(f"env=atari is unknown; choose from {ENVS}") + "$"]),
    ("unknown-algo", ["algo=sac"], [E(f"algo=sac is unknown; choose from {ALGOS}") + "$"]),
    ("unknown-mirror", ["algo/mirror=kl"], [E("algo/mirror=kl is unknown; choose from euclidean, lp") + "$"]),
    ("unknown-experiment", ["+experiment=figure3"], [E("experiment=figure3 is unknown; choose from figure2")]),
    ("unknown-group", ["optimizer=adam"],
     [r"optimizer is an unknown key; choose from algo, budget, (\w+, )*env, num_seeds, (\w+, )*seed, sweep$"]),
    ("unknown-key", ["algo.learning_rate=0.1"],
     [r"algo\.learning_rate is an unknown key; choose from (\w+, )*big_batch, (\w+, )*lr, "]),
    ("key-of-another-option", ["algo/mirror=euclidean", "algo.mirror.p=1.5"],
     [E("algo.mirror.p is an unknown key; choose from name") + "$"]),
    # a key nothing reads: added with +, or of the other form of algo=vrmpo, or of another algorithm family
    ("plus-key-nobody-reads", ["+algo.foo=1"],
     [E("algo.foo is not used by algo=vrmpo (trajectory form) on env=short_corridor; the algo keys it reads are "
        "batch, big_batch, epoch_output, form, gradient, inner_steps, lr, name, step_size") + "$"]),
    ("plus-env-key", ["+env.typo=3"], [E("env.typo is not used by algo=vrmpo (trajectory form) on "
                                         "env=short_corridor; the env keys it reads are gamma, horizon, name, policy")]),
    ("key-of-the-other-vrmpo-form", ["algo.minibatch=50"],
     [E("algo.minibatch is not used by algo=vrmpo (trajectory form) on env=short_corridor")]),
    ("trajectory-key-on-td3", ["env=pendulum", "algo=td3", "+algo.big_batch=5"],
     [E("algo.big_batch is not used by algo=td3 (deterministic form) on env=pendulum; the algo keys it reads are "
        "critics, epoch_steps,")]),
    # out of range
    ("p=1", ["algo.mirror.p=1"], [E("algo.mirror.p must be > 1.0, got 1.0")]),
    ("lr=0", ["algo.lr=0"], [E("algo.lr must be > 0.0, got 0.0")]),
    ("lr=nan", ["algo.lr=nan"], [E("algo.lr must be a finite number > 0.0, got nan")]),
    ("gamma=1.5", ["env.gamma=1.5"], [E("env.gamma must be in (0.0, 1.0], got 1.5")]),
    ("big_batch=0", ["algo.big_batch=0"], [E("algo.big_batch must be >= 1, got 0")]),
    ("num_envs=0", ["env=pendulum", "algo.num_envs=0"], [E("algo.num_envs must be >= 1, got 0")]),
    ("minibatch=0", ["env=pendulum", "algo.minibatch=0"], [E("algo.minibatch must be >= 1, got 0")]),
    ("ppo-minibatches=0", ["env=cartpole", "algo=ppo", "algo.update.minibatches=0"],
     [E("algo.update.minibatches must be >= 1, got 0")]),
    # inner steps: m - 1 >= 1 where the algorithm needs it (module docstring), else >= 0
    ("vrmpo_traj-inner_steps=0", ["algo=vrmpo_traj", "algo.inner_steps=0"],
     [E("algo.inner_steps must be >= 1, got 0 (algo/estimator=recursive corrects its estimate only at inner "
        "steps, so m - 1 >= 1)")]),
    ("vrmpo_ac-inner_steps=0", ["env=pendulum", "algo.inner_steps=0"], [E("algo.inner_steps must be >= 1, got 0")]),
    # wrong types
    ("string-for-number", ["algo.mirror.p=abc"], [E("algo.mirror.p must be a number > 1.0, got 'abc'")]),
    ("list-for-scalar", ["algo.lr=[0.1,0.2]"], [E("algo.lr must be a number > 0.0, got [0.1, 0.2]")]),
    ("float-for-int", ["num_seeds=2.5"], [E("num_seeds must be an integer >= 1, got 2.5")]),
    # env x algo pairs that do not go together
    ("continuous-env-discrete-algo", ["env=hopper", "algo=mpo"],
     [E("algo=mpo is a trajectory method for discrete actions, but env=hopper has continuous actions; "
        "use algo=vrmpo or algo=vrmpo_ac there")]),
    ("discrete-env-algorithm-3", ["env=cartpole", "algo=vrmpo_ac"],
     [E("algo=vrmpo_ac (Algorithm 3) needs continuous actions, but env=cartpole"), E("use algo=vrmpo or algo=vrmpo_traj")]),
    ("td3-on-cartpole", ["env=cartpole", "algo=td3"],
     [E("algo=td3 has a deterministic actor for continuous actions, but env=cartpole has discrete ones; "
        "use algo=ppo or algo=trpo there")]),
    ("diagnostics-without-closed-form", ["env=cartpole", "diagnostics=true"],
     [E("diagnostics=true needs a trajectory algorithm on an env with a closed-form J"),
      E("(random_mdp, short_corridor), not env=cartpole")]),
    ("sweep.p-euclidean", ["algo/mirror=euclidean", "sweep.p=[1.5]"],
     [E("sweep.p needs algo/mirror=lp, but algo/mirror=euclidean")]),
    # budgets and seeds
    ("trajectories=0", ["budget.trajectories=0"], [E("budget.trajectories must be >= 1, got 0")]),
    ("num_seeds=0", ["num_seeds=0"], [E("num_seeds must be >= 1, got 0")]),
    ("devices=0", ["devices=0"], [E("devices must be >= 1, got 0")]),
    ("more-devices-than-visible", ["devices=64"],  # found by vrmpo.shard once JAX starts
     [E("devices=64, but 1 cpu device is visible; set devices=null to use them all") + "$"]),
    # output dirs Hydra cannot make (even as root), reported before anything is imported or trained
    ("run.dir-under-a-file", ["hydra.run.dir={tmp}/file/out"],
     [E("hydra.run.dir: cannot create or write {tmp}/file/out (Not a directory); it must be a directory you can write")]),
    ("run.dir-is-a-file", ["hydra.run.dir={tmp}/file"],
     [E("hydra.run.dir: cannot create or write {tmp}/file (File exists); it must be a directory you can write")]),
    ("run.dir-empty", ["hydra.run.dir="],  # Hydra would write into the current directory
     [E("hydra.run.dir is empty; give it a directory for the run's files (or leave it out for the default)") + "$"]),
    ("sweep.dir-empty", ["-m", "seed=0,1", "hydra.sweep.dir="], [E("hydra.sweep.dir is empty; give it a directory")]),
    # multirun: the first bad job stops the sweep with the same one line
    ("multirun-bad-value", ["-m", "algo.lr=0,-1"], [E("algo.lr must be > 0.0, got 0.0")]),
    ("multirun-overlapping-seeds", ["-m", "seed=0,1", "num_seeds=2", "algo=mpo,vrmpo"],
     [E("seed=0,1 with num_seeds=2 gives jobs overlapping seeds (0-1 and 1-2); seed is the first of num_seeds "
        "consecutive seeds: write num_seeds=1 with seed=0,1, or seed=0,2") + "$"]),
    ("multirun-sweep.dir-under-a-file", ["-m", "seed=0,1", "hydra.sweep.dir={tmp}/file/sweep"],
     [E("hydra.sweep.dir: cannot create or write {tmp}/file/sweep (Not a directory)")]),
]


# The same checks without a subprocess: from_hydra's ConfigError (vrmpo-train prints it as the one line).
IN_PROCESS = [
    ("p=inf", ["algo.mirror.p=inf"], [E("algo.mirror.p must be a finite number > 1.0, got inf")]),
    ("gamma=0", ["env.gamma=0"], [E("env.gamma must be in (0.0, 1.0], got 0.0")]),
    ("batch=0", ["algo.batch=0"], [E("algo.batch must be >= 1, got 0")]),
    ("mpo-inner_steps=-1", ["algo=mpo", "algo.inner_steps=-1"], [E("algo.inner_steps must be >= 0, got -1")]),
    ("scalar-for-list", ["sweep.lr=0.001"], [E("sweep.lr must be a non-empty list such as [1.5,2,3], got 0.001")]),
    ("trajectories-below-one-epoch", ["budget.trajectories=10"],
     [E("budget.trajectories=10 is below one epoch of 32 trajectories (algo.big_batch + algo.inner_steps * "
        "algo.batch)")]),
    ("env_steps=0", ["env=pendulum", "budget.env_steps=0"], [E("budget.env_steps must be >= 1, got 0")]),
    ("env_steps-within-the-warm-up", ["env=pendulum", "algo=td3", "budget.env_steps=1000", "algo.epoch_steps=500",
                                      "algo.start_steps=1000"],
     [E("budget.env_steps=1000 is not above algo.start_steps=1000: the run would only take random actions and "
        "never learn")]),
    ("devices=1.5", ["devices=1.5"], [E("devices must be an integer >= 1, got 1.5")]),
]


def train(tmp_path, *args):
    """vrmpo-train with args, the run and sweep dirs in tmp_path and TINY, unless args set those keys."""
    given = {a.lstrip("+~").split("=")[0] for a in args}
    extra = [d for d in (f"hydra.run.dir={tmp_path / 'out'}", f"hydra.sweep.dir={tmp_path / 'sweep'}", *TINY)
             if d.split("=")[0] not in given]
    return subprocess.run([VRMPO_TRAIN, *args, *extra], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300, check=False)


def assert_rejected(res, tmp_path, patterns):
    everything = res.stdout + res.stderr
    assert "Traceback" not in everything, everything
    assert res.returncode == 2, everything
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("vrmpo-train: error: "), lines[0]
    for pattern in patterns:
        assert re.search(pattern, lines[0]), f"{pattern!r} not in {lines[0]!r}"
    assert not [p for p in tmp_path.rglob("*") if p.name.startswith("metrics") or p.suffix == ".csv"]


@pytest.mark.parametrize("args, patterns", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_naming_key_and_allowed_values(args, patterns, tmp_path):
    (tmp_path / "file").write_text("a regular file\n")
    res = train(tmp_path, *(a.replace("{tmp}", str(tmp_path)) for a in args))
    assert_rejected(res, tmp_path, [p.replace(E("{tmp}"), E(str(tmp_path))) for p in patterns])


def test_cases_are_distinct():
    cases = CASES + IN_PROCESS
    assert len({c[0] for c in cases}) == len({tuple(c[1]) for c in cases}) == len(cases) and len(CASES) >= 20


@pytest.mark.parametrize("overrides, patterns", [c[1:] for c in IN_PROCESS], ids=[c[0] for c in IN_PROCESS])
def test_bad_value_is_one_line_naming_key_and_allowed_values(overrides, patterns, run_config):
    with pytest.raises(ConfigError) as error:
        run_config(*overrides, *(t for t in TINY if t.split("=")[0] not in {o.split("=")[0] for o in overrides}))
    message = str(error.value)
    assert "\n" not in message
    for pattern in patterns:
        assert re.search(pattern, message), f"{pattern!r} not in {message!r}"


@pytest.fixture
def locked_dir(tmp_path):
    """An existing dir no one can write in: chmod 0o555, or as root (whom modes do not stop) chattr +i."""
    locked = tmp_path / "locked"
    locked.mkdir()
    if os.geteuid() != 0:
        locked.chmod(0o555)
        yield locked
        locked.chmod(0o755)
        return
    if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(locked)], capture_output=True,
                                                        check=False).returncode != 0:
        pytest.skip("running as root, and chattr +i does not work here")
    yield locked
    subprocess.run(["chattr", "-i", str(locked)], check=True)


@pytest.mark.parametrize("extra", [[], ["hydra.output_subdir=null", "hydra/job_logging=disabled"]],
                         ids=["default", "hydra-writes-nothing"])
def test_unwritable_run_dir_fails_fast(extra, locked_dir, tmp_path):
    """Hydra's log file or .hydra/ fails, or, where Hydra writes nothing, vrmpo-train's probe does."""
    res = train(tmp_path, f"hydra.run.dir={locked_dir}", *extra)
    assert_rejected(res, tmp_path, [E(f"hydra.run.dir: cannot create or write {locked_dir}"),
                                    "it must be a directory you can write"])


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_inner_step_rule(estimator, run_config):
    """m - 1 = 0 is rejected exactly for the estimators that correct G only at inner steps; 1 always works."""
    run_config("algo=vrmpo_traj", f"algo/estimator={estimator}", "algo.inner_steps=1")
    if estimator in INNER_STEP_ESTIMATORS:
        with pytest.raises(ConfigError, match=E(f"algo.inner_steps must be >= 1, got 0 (algo/estimator={estimator}")):
            run_config("algo=vrmpo_traj", f"algo/estimator={estimator}", "algo.inner_steps=0")
    else:
        assert run_config("algo=vrmpo_traj", f"algo/estimator={estimator}", "algo.inner_steps=0").algo.inner_steps == 0
    assert INNER_STEP_ESTIMATORS == {"recursive", "svrpg", "srvr_pg", "hapg", "page_pg"}
