"""Shared fixtures. The whole session (every xdist worker and the CLI subprocesses) shares one JAX
compilation cache, so a program compiled by one test is loaded, not recompiled, by the next."""

import atexit
import os
import shutil
import tempfile

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:  # the controller; its workers inherit the variables
    _cache = tempfile.mkdtemp(prefix="vrmpo-test-jax-cache-")
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)
    os.environ.update(JAX_COMPILATION_CACHE_DIR=_cache, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
                      JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0")

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (vrmpo.render), before mujoco is imported

import pytest
from hydra import compose, initialize_config_dir

from vrmpo.cli import _conf_dir
from vrmpo.config import from_hydra


@pytest.fixture
def run_config():
    """Composes conf/ with overrides, as vrmpo-train does, and converts it to a RunConfig."""

    def make(*overrides):
        with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
            return from_hydra(compose("config", overrides=list(overrides)))

    return make
