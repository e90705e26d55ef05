"""``vrmpo-train``: the Hydra entry point.

User errors (an unknown group option or key, a bad value) end with one line on
stderr and exit status 2; nothing is trained and no CSV is written.
"""

from __future__ import annotations

import logging
import os
import re
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from omegaconf import DictConfig
from omegaconf.errors import OmegaConfBaseException

from vrmpo.launch import share_machine


def _conf_dir() -> str:
    """``conf/`` ships inside the wheel as ``vrmpo/conf``; a source checkout keeps it at the top."""
    here = Path(__file__).resolve().parent
    installed = here / "conf"
    return str(installed if installed.is_dir() else here.parent / "conf")


class _Abort(BaseException):
    """Carries a ConfigError past Hydra's job wrapper, which reports every Exception at length."""


@hydra.main(config_path=_conf_dir(), config_name="config", version_base="1.3")
def _app(cfg: DictConfig) -> None:
    logging.getLogger().setLevel(logging.WARNING)  # Hydra's job logging is INFO; jax and mjx chat there
    cores = share_machine()  # before JAX starts: gymnax and the envs initialise it on import
    if cores is not None:
        print(f"joblib worker {os.getpid()}: CPU cores {list(cores)}, no GPU preallocation")
    from vrmpo import train
    from vrmpo.config import ConfigError, from_hydra

    try:
        run = from_hydra(cfg)
        train.run(run, HydraConfig.get().runtime.output_dir)
    except ConfigError as error:
        raise _Abort(str(error)) from None


def one_line(error: BaseException) -> str:
    """Folds Hydra's and OmegaConf's multi-line messages into one line."""
    text = str(error)
    missing = re.search(r"Could not find '([\w/]+)/([^']+)'", text)
    options = re.search(r"Available options in '[\w/]+':\n((?:\t.*\n?)+)", text)
    if missing and options:
        choices = ", ".join(o.strip() for o in options.group(1).splitlines() if o.strip())
        return f"{missing.group(1)}={missing.group(2)} is unknown; choose from {choices}"
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("    ")]
    lines = [ln for ln in lines if not ln.startswith(("full_key:", "object_type", "Config search path"))]
    return " ".join(lines) or type(error).__name__


def main() -> None:
    full_error = os.environ.get("HYDRA_FULL_ERROR") == "1"
    os.environ["HYDRA_FULL_ERROR"] = "1"  # let errors reach us instead of Hydra's multi-line report
    try:
        _app()
    except (_Abort, HydraException, OmegaConfBaseException) as error:
        if full_error and not isinstance(error, _Abort):
            raise
        print(f"vrmpo-train: error: {one_line(error)}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
