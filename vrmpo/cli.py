"""``vrmpo-train``: the Hydra entry point.

User errors (an unknown group option or key, a bad value, an output dir that
cannot be created or written) end with one line on stderr and exit status 2;
nothing is trained and no CSV is written. A run that fails once training has
begun (a failed save, a full disk) ends with one line and exit status 1, and
Ctrl-C with one line and 130; either keeps the last checkpoint and writes the
rows so far to metrics.incomplete.csv, and resume=true goes on from there. That holds for every launcher: a job
that fails validation, in this process or in a joblib, Ray or submitit worker,
hands its one line back to this process, which prints it.
"""

from __future__ import annotations

import contextlib
import importlib
import itertools
import logging
import os
import re
import sys
import tempfile
import traceback
from pathlib import Path

import hydra
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig
from omegaconf.errors import OmegaConfBaseException
from tqdm import tqdm

from vrmpo.launch import JOBLIB_LAUNCHER, share_machine


def _conf_dir() -> str:
    """``conf/`` ships inside the wheel as ``vrmpo/conf``; a source checkout keeps it at the top."""
    here = Path(__file__).resolve().parent
    installed = here / "conf"
    return str(installed if installed.is_dir() else here.parent / "conf")


_MAIN_PID: int | None = None  # the process main() runs in; jobs elsewhere are workers


class _Abort(BaseException):
    """Carries a one-line error (message, exit status) past Hydra's job wrapper (which reports every
    Exception at length) when the job runs in main()'s process or a joblib worker (loky re-raises it
    here), so a multirun stops at its first bad job."""


class _JobAbort(Exception):
    """The same from any other launcher's worker (Ray, submitit), which a BaseException would crash:
    Hydra keeps it in the job's return, which comes back pickled and is re-raised here."""


USER_ERROR, RUN_FAILED, INTERRUPTED = 2, 1, 130  # exit statuses


class _HoldJobLine:
    """``sys.stderr`` while Hydra runs, holding back the line Hydra writes before it re-raises a
    failed job's exception in this process (``JobReturn.return_value``). ``main`` drops it for a
    user error, which is reported in one line, and writes it out before any other error."""

    PREFIX = "Error executing job with overrides: "

    def __init__(self, stream):
        self.stream, self.held = stream, []

    def write(self, text: str) -> int:
        if text.startswith(self.PREFIX):
            self.held.append(text)
            return len(text)
        return self.stream.write(text)

    def __getattr__(self, name):
        return getattr(self.stream, name)


@hydra.main(config_path=_conf_dir(), config_name="config", version_base="1.3")
def _app(cfg: DictConfig) -> None:
    logging.getLogger().setLevel(logging.WARNING)  # Hydra's job logging is INFO; jax and mjx chat there
    if (problem := _unwritable(HydraConfig.get().runtime.output_dir)) is not None:
        raise (_Abort if os.getpid() == _MAIN_PID else _JobAbort)(problem, USER_ERROR)  # fail fast, before any import
    cores = share_machine()  # before JAX starts: gymnax and the envs initialise it on import
    if cores is not None:
        print(f"joblib worker {os.getpid()}: CPU cores {list(cores)}, no GPU preallocation")
    from vrmpo.config import ConfigError, from_hydra
    from vrmpo.results import Stopped

    try:
        run = from_hydra(cfg, _given_keys())
        from vrmpo import train  # only now: a bad input is reported without importing the trainer (0.7 s)

        hydra_cfg = HydraConfig.get()
        multirun = hydra_cfg.mode == RunMode.MULTIRUN  # resume=true looks for results in the whole sweep
        with _echo(Path(hydra_cfg.runtime.output_dir) / f"{hydra_cfg.job.name}.log") as echo:
            train.run(run, hydra_cfg.runtime.output_dir, echo=echo, root=hydra_cfg.sweep.dir if multirun else None)
    except (ConfigError, Stopped) as error:
        here = os.getpid() == _MAIN_PID or HydraConfig.get().launcher.get("_target_") == JOBLIB_LAUNCHER
        status = USER_ERROR if isinstance(error, ConfigError) else RUN_FAILED
        raise (_Abort if here else _JobAbort)(str(error), status) from None


def _given_keys() -> list[str]:
    """The config keys this job's command line sets (``algo.lr=0.1``, ``+algo.foo=1``), config groups
    (``algo=td3``) and Hydra's own keys apart."""
    hydra_cfg = HydraConfig.get()
    groups = set(hydra_cfg.runtime.choices)
    overrides = OverridesParser.create().parse_overrides(list(hydra_cfg.overrides.task))
    return [o.key_or_group for o in overrides
            if not o.key_or_group.startswith("hydra") and o.key_or_group not in groups and not o.is_delete()]


@contextlib.contextmanager
def _echo(log_file: Path):
    """What the run says, printed and appended to the job's log file (Hydra's job logging leaves it empty:
    its root logger is held at WARNING here, since jax and mjx chat at INFO)."""
    logger = logging.getLogger("vrmpo.run")
    handler = logging.FileHandler(log_file)
    handler.setFormatter(logging.Formatter("[%(asctime)s] %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False

    def echo(line: str) -> None:
        tqdm.write(line)  # above the progress bar, when there is one
        sys.stdout.flush()
        logger.info(line)

    try:
        yield echo
    finally:
        logger.removeHandler(handler)
        handler.close()


def _dir_problem(key: str, error: OSError) -> str:
    return (f"{key}: cannot create or write {error.filename} ({error.strerror}); "
            f"it must be a directory you can write")


def _unwritable(out_dir: str) -> str | None:
    """The one-line problem with writing into the job's output dir, or None."""
    hydra_cfg = HydraConfig.get()
    key, value = (("hydra.sweep.dir", hydra_cfg.sweep.dir) if hydra_cfg.mode == RunMode.MULTIRUN else
                  ("hydra.run.dir", hydra_cfg.run.dir))
    if not str(value).strip():  # Hydra would write into the current directory
        return f"{key} is empty; give it a directory for the run's files (or leave it out for the default)"
    try:
        tempfile.TemporaryFile(dir=out_dir).close()
    except OSError as error:
        error.filename = out_dir
        multirun = HydraConfig.get().mode == RunMode.MULTIRUN
        return _dir_problem("hydra.sweep.dir" if multirun else "hydra.run.dir", error)
    return None


def _setup_os_error(error: BaseException) -> str | None:
    """One line for an OSError that Hydra met making the output dir, its log file or .hydra/ before
    the job started (mkdir's own error, or the cause of logging's ValueError); None for anything else,
    an OSError raised in the job included."""
    os_error = error
    while os_error is not None and not isinstance(os_error, OSError):
        os_error = os_error.__cause__
    if os_error is None or os_error.filename is None:
        return None
    frames = [frame for frame, _ in traceback.walk_tb(error.__traceback__)]
    if any(frame.f_code is _app.__wrapped__.__code__ for frame in frames):
        return None
    # Hydra's run_job(job_dir_key=...) makes a job's dir; its multirun launcher makes hydra.sweep.dir first
    keys = [f.f_locals["job_dir_key"] for f in frames
            if f.f_code.co_name == "run_job" and "job_dir_key" in f.f_locals]
    return _dir_problem(keys[-1] if keys else "hydra.sweep.dir", os_error)


def _unknown_key(error: BaseException) -> str | None:
    """'<key> is an unknown key; choose from ...' for an override of a key the config lacks: Hydra's
    message names the key, and the OmegaConf error under it holds the node with the keys there are."""
    found = re.match(r"Could not override '([^']+)'", str(error))
    node = getattr(error.__cause__, "parent_node", None)
    if not (found and isinstance(node, DictConfig) and "not in struct" in str(error.__cause__)):
        return None
    keys = ", ".join(sorted(str(k) for k in node if k != "hydra"))
    return f"{found.group(1)} is an unknown key; choose from {keys}"


def one_line(error: BaseException) -> str:
    """Folds Hydra's and OmegaConf's multi-line messages into one line."""
    if (unknown := _unknown_key(error)) is not None:
        return unknown
    text = str(error)
    missing = re.search(r"Could not find '([\w/]+)/([^']+)'", text)
    options = re.search(r"Available options in '[\w/]+':\n((?:\t.*\n?)+)", text)
    if missing and options:
        choices = ", ".join(o.strip() for o in options.group(1).splitlines() if o.strip())
        return f"{missing.group(1)}={missing.group(2)} is unknown; choose from {choices}"
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("    ")]
    lines = [ln for ln in lines if not ln.startswith(("full_key:", "object_type", "Config search path"))]
    return " ".join(lines) or type(error).__name__


def _overlapping_seeds(args: list[str]) -> str | None:
    """The one-line problem with a multirun whose jobs would train the same seeds (``seed`` is the first of
    ``num_seeds`` consecutive seeds, so ``seed=0,1`` with ``num_seeds=8`` trains seeds 1-7 twice), or None."""
    if not {"-m", "--multirun"} & set(args):
        return None
    try:
        parsed = OverridesParser.create().parse_overrides([a for a in args if not a.startswith("-")])
    except HydraException:
        return None  # the run itself reports it
    values = {o.key_or_group: (list(o.sweep_string_iterator()) if o.is_sweep_override()
                               else [o.get_value_element_as_str()]) for o in parsed}
    if "num_seeds" not in values:
        first = [f"{o.get_key_element()}={values[o.key_or_group][0]}" for o in parsed
                 if not o.key_or_group.startswith("hydra")]
        try:
            with initialize_config_dir(config_dir=_conf_dir(), version_base="1.3"):
                values["num_seeds"] = [str(compose("config", overrides=first).num_seeds)]
        except Exception:  # noqa: BLE001  (a bad override: the run itself reports it)
            return None
    try:
        pairs = sorted({(int(s), int(n)) for s in values.get("seed", ["0"]) for n in values["num_seeds"]})
    except ValueError:
        return None
    for (a, n), (b, m) in itertools.combinations(pairs, 2):
        if a < b + m and b < a + n:
            step = max(n for _, n in pairs)
            return (f"seed={','.join(values.get('seed', ['0']))} with num_seeds={','.join(values['num_seeds'])} gives "
                    f"jobs overlapping seeds ({a}-{a + n - 1} and {b}-{b + m - 1}); seed is the first of num_seeds "
                    f"consecutive seeds: write num_seeds=1 with seed=0,1, or seed=0,{step}")
    return None


def main() -> None:
    global _MAIN_PID
    if sys.argv[1:] == ["--version"]:  # Hydra's own parser has no such flag
        from vrmpo.results import version

        print(f"vrmpo-train {version()}")
        return
    if (problem := _overlapping_seeds(sys.argv[1:])) is not None:
        print(f"vrmpo-train: error: {problem}", file=sys.stderr)
        sys.exit(USER_ERROR)
    _MAIN_PID = os.getpid()
    full_error = os.environ.get("HYDRA_FULL_ERROR") == "1"
    os.environ["HYDRA_FULL_ERROR"] = "1"  # let errors reach us instead of Hydra's multi-line report
    stderr = sys.stderr
    sys.stderr = hold = _HoldJobLine(stderr)
    try:
        _app()
    except (_Abort, _JobAbort) as error:
        message, status = error.args
        print(f"vrmpo-train: error: {message}", file=stderr)
        sys.exit(status)
    except (HydraException, OmegaConfBaseException) as error:
        if full_error:
            stderr.write("".join(hold.held))
            raise
        print(f"vrmpo-train: error: {one_line(error)}", file=stderr)
        sys.exit(USER_ERROR)
    except KeyboardInterrupt as error:
        if full_error:
            raise
        from vrmpo.results import RESUME, Interrupted

        # the run's own advice once training began (host-stepped envs keep no checkpoint)
        again = error.args[0] if isinstance(error, Interrupted) else RESUME
        print(f"vrmpo-train: interrupted; {again}", file=stderr)
        sys.exit(INTERRUPTED)
    except Exception as error:
        if full_error or (problem := _setup_os_error(error)) is None:
            stderr.write("".join(hold.held))
            raise
        print(f"vrmpo-train: error: {problem}", file=stderr)
        sys.exit(USER_ERROR)
    except BaseException:
        stderr.write("".join(hold.held))
        raise
    finally:
        sys.stderr = stderr


if __name__ == "__main__":  # python -m vrmpo.cli: run the importable vrmpo.cli, not this __main__
    importlib.import_module("vrmpo.cli").main()  # copy, so workers pickle its task by reference
