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
