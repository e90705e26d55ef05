"""The Hydra config, converted once into frozen, validated dataclasses.

Every check raises ``ConfigError`` with one line naming the key, the value and
what is allowed; nothing here writes back into the Hydra config.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from vrmpo import envs, estimators, mirror, policies
from vrmpo.algos.pg import EPOCH_OUTPUTS, Static
from vrmpo.rollout import GRADIENTS


class ConfigError(ValueError):
    """A bad config value; its message is one line for the user."""


@dataclass(frozen=True)
class EnvConfig:
    name: str
    horizon: int
    gamma: float
    policy: str
    policy_options: dict[str, Any]


@dataclass(frozen=True)
class AlgoConfig:
    name: str
    estimator: str
    gradient: str
    mirror: str
    p: float  # 2.0 for the Euclidean map
    lr: float
    big_batch: int
    batch: int
    inner_steps: int
    epoch_output: str
    step_size: str


@dataclass(frozen=True)
class RunConfig:
    env: EnvConfig
    algo: AlgoConfig
    seed: int
    num_seeds: int
    trajectories: int  # budget per run
    sweep_p: tuple[float, ...]  # the p values of the grid
    sweep_lr: tuple[float, ...]  # the learning rates of the grid

    @property
    def seeds(self) -> range:
        return range(self.seed, self.seed + self.num_seeds)

    def static(self) -> Static:
        a = self.algo
        per_epoch = a.big_batch + a.inner_steps * a.batch
        epochs = self.trajectories // per_epoch
        if epochs < 1:
            raise ConfigError(
                f"budget.trajectories={self.trajectories} is below one epoch of {per_epoch} trajectories "
                f"(algo.big_batch + algo.inner_steps * algo.batch)")
        return Static(a.estimator, a.gradient, a.mirror, epochs, a.big_batch, a.batch,
                      a.inner_steps, a.epoch_output, self.env.horizon, a.step_size)


def _describe(value) -> str:
    return repr(value) if isinstance(value, str) else str(value)


def _number(cfg: DictConfig, key: str, kind: type, low=None, high=None, low_open=False,
            high_open=False, value=None):
    """cfg[key] as ``kind`` (int or float), checked against [low, high] (open ends as flagged)."""
    value = OmegaConf.select(cfg, key) if value is None else value
    is_number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is int and not (is_number and float(value).is_integer()):
        raise ConfigError(f"{key} must be an integer, got {_describe(value)}")
    if kind is float and not is_number:
        raise ConfigError(f"{key} must be a number, got {_describe(value)}")
    value = kind(value)
    if low is not None and (value < low or (low_open and value == low)):
        raise ConfigError(f"{key} must be {'>' if low_open else '>='} {low}, got {value}")
    if high is not None and (value > high or (high_open and value == high)):
        raise ConfigError(f"{key} must be {'<' if high_open else '<='} {high}, got {value}")
    return value


def _choice(cfg: DictConfig, key: str, allowed) -> str:
    value = OmegaConf.select(cfg, key)
    if value not in allowed:
        raise ConfigError(f"{key}={_describe(value)} is unknown; choose from {', '.join(sorted(allowed))}")
    return value


def _grid(cfg: DictConfig, key: str, default: float, **bounds) -> tuple[float, ...]:
    values = OmegaConf.select(cfg, key)
    if values is None:
        return (default,)
    if not isinstance(values, ListConfig) or len(values) == 0:
        raise ConfigError(f"{key} must be a non-empty list such as [1.5,2,3], got {_describe(values)}")
    return tuple(_number(cfg, f"{key}[{i}]", float, value=v, **bounds) for i, v in enumerate(values))


def from_hydra(cfg: DictConfig) -> RunConfig:
    """Validates the composed Hydra config and returns it as a ``RunConfig``."""
    policy_options = OmegaConf.to_container(cfg.env.policy, resolve=True)
    del policy_options["name"]
    env = EnvConfig(
        name=_choice(cfg, "env.name", envs.ENVS),
        horizon=_number(cfg, "env.horizon", int, low=1),
        gamma=_number(cfg, "env.gamma", float, low=0.0, high=1.0, low_open=True),
        policy=_choice(cfg, "env.policy.name", policies.POLICIES),
        policy_options=policy_options,
    )
    mirror_name = _choice(cfg, "algo.mirror.name", mirror.MIRRORS)
    p = _number(cfg, "algo.mirror.p", float, low=1.0, low_open=True) if mirror_name == "lp" else 2.0
    inner_steps = _number(cfg, "algo.inner_steps", int, low=0)
    algo = AlgoConfig(
        name=OmegaConf.select(cfg, "algo.name"),
        estimator=_choice(cfg, "algo.estimator.name", estimators.ESTIMATORS),
        gradient=_choice(cfg, "algo.gradient", GRADIENTS),
        mirror=mirror_name,
        p=p,
        lr=_number(cfg, "algo.lr", float, low=0.0, low_open=True),
        big_batch=_number(cfg, "algo.big_batch", int, low=1),
        batch=_number(cfg, "algo.batch", int, low=1),
        inner_steps=inner_steps,
        epoch_output=_choice(cfg, "algo.epoch_output", EPOCH_OUTPUTS),
        step_size=_choice(cfg, "algo.step_size", mirror.STEP_SIZES),
    )
    if mirror_name != "lp" and OmegaConf.select(cfg, "sweep.p") is not None:
        raise ConfigError(f"sweep.p needs algo/mirror=lp, but algo/mirror={mirror_name}")
    run = RunConfig(
        env=env,
        algo=algo,
        seed=_number(cfg, "seed", int, low=0),
        num_seeds=_number(cfg, "num_seeds", int, low=1),
        trajectories=_number(cfg, "budget.trajectories", int, low=1),
        sweep_p=_grid(cfg, "sweep.p", p, low=1.0, low_open=True),
        sweep_lr=_grid(cfg, "sweep.lr", algo.lr, low=0.0, low_open=True),
    )
    run.static()  # checks the budget covers one epoch
    return run
