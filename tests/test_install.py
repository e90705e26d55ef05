"""Installing: a plain, non-editable install finds conf/ from any working directory; the GPU extra resolves."""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[1]


def test_non_editable_install_runs_from_another_directory(tmp_path):
    source = tmp_path / "src"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(
        ".git", ".venv*", "results", "outputs", "multirun", "build", "*.egg-info", "__pycache__", ".whl"))
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site),
                    str(source)], check=True, timeout=600)
    shutil.rmtree(source)  # nothing may point back into a source tree
    assert (site / "vrmpo" / "conf" / "config.yaml").is_file()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run([sys.executable, "-c", "import vrmpo.cli as c; print(c._conf_dir())"],
                           cwd=elsewhere, env=env, capture_output=True, text=True, check=True)
    assert where.stdout.strip() == str(site / "vrmpo" / "conf")
    res = subprocess.run([str(site / "bin" / "vrmpo-train"), "algo=mpo", "num_seeds=1",
                          "budget.trajectories=10", "hydra.run.dir=out"],
                         cwd=elsewhere, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    assert pd.read_csv(elsewhere / "out" / "metrics.csv").algo.unique().tolist() == ["mpo"]


def _pins_and_project() -> tuple[dict[str, str], dict]:
    """({package: pinned version}, pyproject's [project] table)."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    return dict(line.split("#")[0].strip().split("==") for line in project["dependencies"]), project


@pytest.mark.slow  # asks the package index (about 30 s)
def test_the_cuda12_extra_resolves_to_the_cuda_build_of_the_pinned_jax(tmp_path):
    pins, project = _pins_and_project()
    (extra,) = project["optional-dependencies"]["cuda12"]
    assert extra == f"jax[cuda12]=={pins['jax']}"
    report = tmp_path / "report.json"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--dry-run", "--ignore-installed", "--report",
                    str(report), extra, f"jaxlib=={pins['jaxlib']}", f"numpy=={pins['numpy']}"], check=True,
                   timeout=600)
    chosen = {i["metadata"]["name"].replace("_", "-").lower(): i["metadata"]["version"]
              for i in json.loads(report.read_text())["install"]}
    assert chosen["jax-cuda12-plugin"] == chosen["jax-cuda12-pjrt"] == chosen["jaxlib"] == pins["jax"]
    assert chosen["numpy"] == pins["numpy"]
