"""Saved policies (policy.npz) and vrmpo-eval: the file round-trips and runs no code, the last evaluation
of a finished run is repeated exactly, a CartPole policy scores alike in gymnax and gymnasium, videos
have the episode's frames, and bad input ends in one line with nothing written."""

import json
import math
import os
import shutil
import subprocess
import sys

import imageio.v3 as iio
import jax
import numpy as np
import pandas as pd
import pytest

from vrmpo import evaluate, saved_policy, train
from vrmpo.results import METRICS_FILE, RUN_FILE

pytestmark = pytest.mark.xdist_group("eval")  # one worker trains the runs below once

PENDULUM = ["env=pendulum", "budget.env_steps=600", "algo.epoch_steps=200", "algo.start_steps=100",
            "algo.hidden=[16,16]", "algo.eval_episodes=3", "num_seeds=2"]
RUNS = {
    "td3": ["algo=td3", *PENDULUM],
    "vrmpo_ac": ["algo=vrmpo", *PENDULUM, "sweep.p=[1.5,2]"],
    "ppo": ["env=cartpole", "algo=ppo", "budget.env_steps=4000", "algo.epoch_steps=1000", "num_seeds=2",
            "algo.eval_episodes=5"],
    "trajectory": ["algo=vrmpo", "num_seeds=2", "budget.trajectories=200"],  # the Short Corridor
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory, request):
    """Each of RUNS trained once, on demand: name -> run dir."""
    from hydra import compose, initialize_config_dir

    from vrmpo.cli import _conf_dir
    from vrmpo.config import from_hydra

    made = {}

    def get(name):
        if name not in made:
            with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
                run = from_hydra(compose("config", overrides=RUNS[name]))
            made[name] = tmp_path_factory.mktemp(name)
            train.run(run, made[name], echo=lambda line: None)
        return made[name]

    return get


def play(capsys, *args):
    evaluate.main([str(a) for a in args])
    return capsys.readouterr().out


def fails(capsys, *args) -> str:
    with pytest.raises(SystemExit) as exit_:
        evaluate.main([str(a) for a in args])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


def test_a_saved_policy_loads_back_exactly_and_restores_into_its_tree(tmp_path):
    learner = {"net": [(np.arange(6, dtype=np.float32).reshape(2, 3), np.float32([[1e-30], [np.inf]]))],
               "count": np.int32([3, 4]), "key_data": np.uint32([[1, 2], [3, 4]]), "flag": np.array([True, False])}
    path = saved_policy.save(tmp_path / "policy.npz", {"env": "x", "algo": "y"}, [0, 1], [2.0, 2.0],
                             [0.1, 0.2], [0, 3], None, learner)
    saved = saved_policy.load(path)
    assert saved.meta["format"] == saved_policy.FORMAT and saved.meta["env"] == "x"
    np.testing.assert_array_equal(saved.diverged, [0, 3])
    template = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), learner)
    back = saved_policy.restore(saved, template, path)
    for want, have in zip(jax.tree.leaves(learner), jax.tree.leaves(back)):
        assert have.dtype == want.dtype and have.tobytes() == want.tobytes()
    other = jax.tree.map(lambda x: jax.ShapeDtypeStruct((3, *x.shape[1:]), x.dtype), learner)
    with pytest.raises(saved_policy.PolicyError, match="builds"):
        saved_policy.restore(saved, other, path)


def test_every_member_of_a_run_has_its_final_learner_saved(runs):
    run_dir = runs("td3")
    saved = saved_policy.load(run_dir / saved_policy.POLICY_FILE)
    assert saved.meta["config"]["algo"]["name"] == "td3" and saved.meta["action_high"] == 2.0
    assert any(name.startswith(".critic") for name in saved.meta["leaves"])  # critics kept, to train on
    np.testing.assert_array_equal(saved.seed, [0, 1])
    assert saved.eval_key.shape == (2, 2) and all(leaf.shape[0] == 2 for leaf in saved.leaves)
    record = json.loads((run_dir / RUN_FILE).read_text())
    assert record["policy"] == saved_policy.POLICY_FILE and record["timing"]["policy_bytes"] > 0


@pytest.mark.parametrize("name", ["td3", "vrmpo_ac", "ppo"])
def test_eval_repeats_the_runs_last_evaluation_exactly(runs, capsys, name):
    run_dir = runs(name)
    out = play(capsys, run_dir)
    assert "the keys of the run's last evaluation" in out
    frame = pd.read_csv(run_dir / METRICS_FILE)
    keys = [c for c in ("seed", "p") if c in frame]
    last = frame[frame.epoch == frame.epoch.max()].set_index(keys).eval_return_mean.sort_index()
    played = pd.read_csv(run_dir / evaluate.EVAL_FILE).groupby(keys)["return"].mean().sort_index()
    np.testing.assert_allclose(played.to_numpy(), last.to_numpy(), rtol=1e-6)  # the CSVs' 7 digits


def test_a_trajectory_policy_samples_its_softmax_and_scores_its_exact_value(runs, capsys):
    """The Short Corridor's closed-form J of the saved theta against 400 sampled episodes."""
    from vrmpo import envs

    run_dir = runs("trajectory")
    play(capsys, run_dir, "--episodes", 400, "--seed", 3)
    first = pd.read_csv(run_dir / evaluate.EVAL_FILE)
    play(capsys, run_dir, "--episodes", 400, "--seed", 3)
    pd.testing.assert_frame_equal(pd.read_csv(run_dir / evaluate.EVAL_FILE), first)  # seeded: the same again
    saved = saved_policy.load(run_dir / saved_policy.POLICY_FILE)
    env = envs.make("short_corridor")
    for m, theta in enumerate(saved.leaves[0]):
        exact = float(env.exact_objective(theta))
        returns = first[first.seed == saved.seed[m]]["return"]
        assert abs(returns.mean() - exact) < 4 * returns.std() / math.sqrt(len(returns))


def test_a_cartpole_policy_scores_alike_in_gymnax_and_gymnasium(runs, capsys):
    run_dir = runs("ppo")
    play(capsys, run_dir, "--episodes", 20, "--seed", 0)
    gymnax = pd.read_csv(run_dir / evaluate.EVAL_FILE)
    out = play(capsys, run_dir, "--episodes", 20, "--env-backend", "gymnasium", "--out", run_dir / "gym")
    assert "on gymnasium" in out
    gym = pd.read_csv(run_dir / "gym" / evaluate.EVAL_FILE)
    assert set(gym.backend) == {"gymnasium"} and set(gymnax.backend) == {"gymnax"}
    for seed in (0, 1):
        a, b = gymnax[gymnax.seed == seed]["return"], gym[gym.seed == seed]["return"]
        spread = math.sqrt(a.var() / len(a) + b.var() / len(b))
        assert abs(a.mean() - b.mean()) <= 4 * spread + 1e-6, (a.describe(), b.describe())


def test_a_cartpole_video_has_a_frame_per_kept_step(runs, capsys, tmp_path):
    run_dir = runs("ppo")
    out = play(capsys, run_dir, "--episodes", 2, "--seed", 1, "--video", tmp_path / "cartpole.mp4",
               "--out", tmp_path)
    rows = pd.read_csv(tmp_path / evaluate.EVAL_FILE)
    best = rows.groupby("seed")["return"].mean().idxmax()
    length = rows[rows.seed == best].length.max()
    frames = iio.imread(tmp_path / "cartpole.mp4", index=None)
    assert frames.shape == (math.ceil((length + 1) / 2), 400, 600, 3)  # 50 steps/s kept at 25 fps
    assert f"{frames.shape[0]} frames at 25 fps, seed {best}" in out


def test_mujoco_frames_of_hopper_render_on_the_cpu(tmp_path):
    """brax's MJX Hopper model drawn at five poses, in a process of its own (MUJOCO_GL is read at import)."""
    code = f"""
import numpy as np
from vrmpo import envs, render
env = envs.make("hopper")
q = np.tile(env.mj_model.qpos0, (5, 1))
q[:, 0] = np.linspace(0, 1, 5)  # the torso moves forward
frames = render.mujoco_frames(env.mj_model, q)
render.write(__import__("pathlib").Path({str(tmp_path / "hopper.gif")!r}), frames, 25)
print(len({{f.tobytes() for f in frames}}))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=False,
                          env={**os.environ, "MUJOCO_GL": "egl"})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split()[-1] == "5"  # five different frames (the camera follows, the floor moves)
    frames = iio.imread(tmp_path / "hopper.gif", index=None)
    assert frames.shape[1:3] == (240, 320) and frames.shape[0] == 5


def test_a_multirun_dir_plays_every_job_and_report_lists_the_policies(runs, capsys, tmp_path):
    from vrmpo import report

    for job, name in (("0", "td3"), ("1", "vrmpo_ac")):
        shutil.copytree(runs(name), tmp_path / "sweep" / job)
    play(capsys, tmp_path / "sweep", "--episodes", 1, "--member", "seed=1")
    rows = pd.read_csv(tmp_path / "sweep" / evaluate.EVAL_FILE, dtype={"run": str})
    assert sorted(rows.run.unique()) == ["0", "1"] and set(rows.seed) == {1} and len(rows) == 3  # p 1.5, 2
    report.main([str(tmp_path / "sweep")])
    listed = (tmp_path / "sweep" / "report" / "policies.md").read_text()
    assert "0/policy.npz" in listed and "1/policy.npz" in listed


def test_bad_input_is_one_line_and_writes_nothing(runs, capsys, tmp_path):
    run_dir = runs("td3")
    assert "no saved policy" in fails(capsys, tmp_path)
    assert "no such member" in fails(capsys, run_dir, "--member", "seed=9")
    assert "no Gymnasium twin" in fails(capsys, runs("trajectory"), "--env-backend", "gymnasium")
    assert "has no renderer" in fails(capsys, runs("trajectory"), "--video", tmp_path / "v.gif")
    assert ".mp4 or .gif" in fails(capsys, run_dir, "--video", tmp_path / "v.avi")
    evil = tmp_path / "evil"
    evil.mkdir()
    np.savez(evil / saved_policy.POLICY_FILE, meta=np.array("{}"), payload=np.array([print], dtype=object))
    assert "pickled object" in fails(capsys, evil)
    old = tmp_path / "old"
    shutil.copytree(run_dir, old)
    with np.load(old / saved_policy.POLICY_FILE) as archive:
        arrays = dict(archive)
    arrays["meta"] = np.array(json.dumps({**json.loads(str(arrays["meta"])), "format": 0}))
    np.savez(old / saved_policy.POLICY_FILE, **arrays)
    (old / evaluate.EVAL_FILE).unlink(missing_ok=True)
    assert "format 0" in fails(capsys, old)
    assert not any(p.name == evaluate.EVAL_FILE for p in tmp_path.rglob("*"))


def test_a_missing_video_library_is_one_line(runs, capsys, tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "imageio_ffmpeg" else
                        real(name, *a))
    assert "imageio-ffmpeg" in fails(capsys, runs("ppo"), "--video", tmp_path / "v.mp4", "--out", tmp_path)
    assert not (tmp_path / evaluate.EVAL_FILE).exists()
