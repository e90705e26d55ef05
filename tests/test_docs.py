"""Every ``vrmpo-train``, ``vrmpo-report`` and ``vrmpo-eval`` example in README.md and docs/ works as written.

Each example's config is composed and checked as ``vrmpo-train`` checks it (every job of a multirun, the
overlapping-seeds check included). The examples that train on the CPU in seconds are then run for real,
in the pages' order and in one working directory, the reports and evaluations last (so ``vrmpo-report
runs/demo`` reads what ``vrmpo-train hydra.run.dir=runs/demo`` wrote), with their budgets cut to a few epochs. The
MJX examples (a minute of compiling each on the CPU; MJX training is covered by test_checkpoint_mjx.py)
and those in ``NOT_HERE`` are checked without training.
"""

import itertools
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from budgets import ALGOS, TINY
from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser

from vrmpo import envs
from vrmpo.cli import _conf_dir, _overlapping_seeds
from vrmpo.config import from_hydra

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TOOLS = {"vrmpo-train": [sys.executable, "-m", "vrmpo.cli"], "vrmpo-report": [sys.executable, "-m", "vrmpo.report"],
         "vrmpo-eval": [sys.executable, "-m", "vrmpo.evaluate"]}
PLACEHOLDERS = {"RUNS": "runs/demo", "RUNS_DIR": "runs/demo"}  # what a page names in the abstract
# checked, not run: launchers with tests of their own (test_launchers.py), the whole Figure 2 preset (15 jobs;
# test_cli.py runs it), and a split across more devices than the CPU has
NOT_HERE = re.compile(r"hydra/launcher=(ray|submitit_\w+)|\+experiment=figure2|devices=\d+")


def examples(page: Path) -> list[tuple[dict[str, str], list[str]]]:
    """(environment, argv) of every vrmpo-train/vrmpo-report command in the page's code blocks, in order."""
    blocks = re.findall(r"```(?:bash|sh)?\n(.*?)```", page.read_text(), re.DOTALL)
    found = []
    for line in itertools.chain.from_iterable(b.splitlines() for b in blocks):
        for command in line.split("&&"):
            words = shlex.split(command, comments=True)
            env = {}
            while words and re.fullmatch(r"[A-Z_]+=.*", words[0]):
                key, value = words.pop(0).split("=", 1)
                env[key] = value
            if words and words[0] in TOOLS:
                found.append((env, [PLACEHOLDERS.get(w, w) for w in words]))
    return found


EXAMPLES = [(page.name, env, argv) for page in PAGES for env, argv in examples(page)]


def test_the_pages_have_examples():
    assert len(EXAMPLES) > 20 and {p for p, _, a in EXAMPLES if a[0] == "vrmpo-train"} >= {"README.md"}


def _jobs(args: list[str]) -> list[list[str]]:
    """The overrides of each job a (multi)run makes: sweeps expanded, Hydra's own keys left out."""
    parsed = OverridesParser.create().parse_overrides([a for a in args if not a.startswith("-")])
    values = [[f"{o.get_key_element()}={v}" for v in (o.sweep_string_iterator() if o.is_sweep_override()
                                                      else [o.get_value_element_as_str()])]
              for o in parsed if not o.key_or_group.startswith("hydra")]
    return [list(job) for job in itertools.product(*values)]


def _compose(overrides: list[str]):
    with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
        return compose("config", overrides=overrides)


def _given(job: list[str]) -> list[str]:
    """The config keys a job's overrides set, config groups (a folder of conf/) apart: as vrmpo-train passes them."""
    keys = [o.split("=", 1)[0].lstrip("+~") for o in job]
    return [k for k in keys if not (Path(_conf_dir()) / k).is_dir()]


@pytest.mark.parametrize(("page", "env", "argv"), [e for e in EXAMPLES if e[2][0] == "vrmpo-train"],
                         ids=lambda x: x if isinstance(x, str) else None)
def test_every_training_example_is_a_valid_config(page, env, argv):
    args = argv[1:]
    if _flags(args):
        return  # run below
    assert _overlapping_seeds(args) is None, _overlapping_seeds(args)
    for job in _jobs(args):
        from_hydra(_compose(job), _given(job))  # raises ConfigError, as vrmpo-train would refuse it


def _flags(args: list[str]) -> bool:
    return bool({"--help", "--version", "--cfg"} & set(args))


def _cheap(argv: list[str]) -> bool:
    """Whether the example trains on the CPU in seconds (or trains nothing)."""
    if argv[0] != "vrmpo-train" or _flags(argv):
        return True
    if any(NOT_HERE.fullmatch(a) for a in argv):
        return False
    return all(_compose(job).env.name not in envs.MUJOCO for job in _jobs(argv[1:]))


def _tiny(argv: list[str]) -> list[str]:
    """Overrides that cut the example's budget to a few epochs, the same for every job of a multirun."""
    if argv[0] != "vrmpo-train" or _flags(argv):
        return []
    configs = [_compose(job) for job in _jobs(argv[1:])]
    if all(c.algo.form in ("deterministic", "on_policy", "actor_critic") for c in configs):
        keys = dict(o.split("=", 1) for c in configs for o in (*TINY, *ALGOS.get(c.algo.name, ALGOS["vrmpo"])))
        keys.pop("num_seeds")
        keys["checkpoint.every"] = "0"
        return [f"{k}={v}" for k, v in keys.items() if all(_has(c, k) for c in configs)]
    epochs = [from_hydra(c).static() for c in configs]
    return [f"budget.trajectories={2 * max(s.big_batch + s.inner_steps * s.batch for s in epochs)}",
            "checkpoint.chunks=2"]


def _has(cfg, key: str) -> bool:
    node = cfg
    for part in key.split("."):
        if part not in node:
            return False
        node = node[part]
    return True


@pytest.mark.slow
def test_the_cpu_examples_run_as_written(tmp_path):
    """In one working directory: every page's training examples in order, then the reports and evaluations,
    which read them."""
    order = sorted((e for e in EXAMPLES if _cheap(e[2])), key=lambda e: e[2][0] != "vrmpo-train")
    for page, env, argv in order:
        command = [*TOOLS[argv[0]], *argv[1:], *_tiny(argv)]
        res = subprocess.run(command, cwd=tmp_path, env={**os.environ, **env}, capture_output=True, text=True,
                             timeout=600, check=False)
        assert res.returncode == 0, f"{page}: {shlex.join(argv)}\n{res.stdout[-2000:]}\n{res.stderr[-3000:]}"
