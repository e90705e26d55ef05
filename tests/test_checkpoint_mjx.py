"""Checkpoint and resume on MJX tasks, whose brax states carry zero-size leaves: Hopper (contacts, a
termination) with PPO, and InvertedPendulum with every algorithm of Table 2. Every MJX task's state
is the same brax ``State`` over mjx ``Data``, only its sizes differ, and the leaf kinds are checked
one by one below, so the other tasks would repeat these cases at a compile each. Each case trains whole
once, is stopped after its first save, and is resumed; the resumed CSV must equal the uninterrupted one
byte for byte. The three runs of a case share one compile (the session's persistent compilation cache)."""

import jax
import numpy as np
import pytest
from budgets import ALGOS, TINY

from vrmpo import train
from vrmpo.checkpoint import DIRECTORY, Checkpoints
from vrmpo.config import ConfigError
from vrmpo.results import METRICS_FILE

CASES = sorted({("hopper", "ppo"), *(("inverted_pendulum", algo) for algo in ALGOS)})


def _stop_after(progress_lines: int):
    """An echo that stops the run (as a kill would) at its ``progress_lines``-th progress line."""
    seen = []

    def echo(line):
        seen.append(line)
        if sum(ln.lstrip().startswith("epoch") for ln in seen) == progress_lines:
            raise KeyboardInterrupt

    return echo


@pytest.mark.slow
@pytest.mark.parametrize(("env", "algo"), CASES)
def test_an_mjx_run_stopped_after_a_save_resumes_to_the_uninterrupted_csv(env, algo, run_config, tmp_path):
    overrides = (f"env={env}", f"algo={algo}", *TINY, *ALGOS[algo])
    train.run(run_config(*overrides), tmp_path / "whole", echo=lambda line: None)
    with pytest.raises(KeyboardInterrupt):
        train.run(run_config(*overrides), tmp_path / "cut", echo=_stop_after(2))
    saved = list((tmp_path / "cut" / DIRECTORY).glob("*/1"))  # after chunk 1: chunk 2's save comes after its line
    assert len(saved) == 1 and not (tmp_path / "cut" / METRICS_FILE).exists()
    lines = []
    train.run(run_config(*overrides, "resume=true"), tmp_path / "cut", echo=lines.append)
    assert any("after chunk 1/3" in ln for ln in lines), lines
    assert (tmp_path / "cut" / METRICS_FILE).read_bytes() == (tmp_path / "whole" / METRICS_FILE).read_bytes()


def test_a_state_with_zero_size_scalar_integer_boolean_and_key_leaves_round_trips(tmp_path):
    state = {"empty": np.zeros((0,), np.float32), "empty_2d": np.zeros((3, 0), np.int32),
             "scalar": np.float32(2.5), "ints": np.arange(4, dtype=np.int32), "flags": np.array([True, False]),
             "keys": jax.random.split(jax.random.key(3), 2), "bytes": np.full((2, 3), 7, np.uint8)}
    metrics = {"eval_return_mean": np.arange(6.0).reshape(2, 3)}
    store = Checkpoints(tmp_path, "0123456789abcdef" * 4)
    store.save(2, state, metrics)
    chunks, back, saved = store.restore(jax.eval_shape(lambda: state))
    assert chunks == 2 and saved.keys() == metrics.keys()
    np.testing.assert_array_equal(saved["eval_return_mean"], metrics["eval_return_mean"])
    for name, want in state.items():
        have = back[name]
        assert have.shape == np.shape(want) and have.dtype == want.dtype, name
        if name == "keys":
            have, want = jax.random.key_data(have), jax.random.key_data(want)
        np.testing.assert_array_equal(have, want)


def test_a_checkpoint_of_another_tree_is_refused(tmp_path):
    def tree(*sizes):
        return {"empty": np.zeros((0,), np.float32), **{f"x{i}": np.ones(n, np.float32) for i, n in enumerate(sizes)}}

    store = Checkpoints(tmp_path, "f" * 64)
    store.save(1, tree(2), {"m": np.ones((1, 1))})
    with pytest.raises(ConfigError, match="not this config's"):
        store.restore(jax.eval_shape(lambda: tree(2, 1)))
    with pytest.raises(ConfigError, match=r"holds a float32\[2\] where this config has float32\[3\]"):
        store.restore(jax.eval_shape(lambda: tree(3)))
