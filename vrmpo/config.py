"""The Hydra config, converted once into frozen, validated dataclasses.

Every check raises ``ConfigError`` with one line naming the key, the value and
what is allowed; nothing here writes back into the Hydra config.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from vrmpo import envs, estimators, mirror, policies
from vrmpo.algos import vrmpo_ac
from vrmpo.algos.pg import EPOCH_OUTPUTS, Static
from vrmpo.rollout import GRADIENTS

FORMS = ("trajectory", "actor_critic")  # algo.form; "auto" picks by the env's action space


class ConfigError(ValueError):
    """A bad config value; its message is one line for the user."""


@dataclass(frozen=True)
class EnvConfig:
    name: str
    horizon: int
    gamma: float
    continuous: bool
    backend: str | None  # brax envs only (mjx, generalized, ...)
    policy: str | None  # discrete-action envs only
    policy_options: dict[str, Any]

    @property
    def options(self) -> dict[str, Any]:
        """Keyword arguments of ``vrmpo.envs.make``."""
        return {} if self.backend is None else {"backend": self.backend}


@dataclass(frozen=True)
class AlgoConfig:
    """The trajectory form (Algorithms 1 and 2, and REINFORCE/VPG)."""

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
    form: str = "trajectory"


@dataclass(frozen=True)
class ActorCriticConfig:
    """The actor-critic form of VRMPO (Algorithm 3); see ``vrmpo.algos.vrmpo_ac``."""

    name: str
    p: float
    lr: float
    epoch_steps: int
    settings: vrmpo_ac.Settings
    form: str = "actor_critic"


@dataclass(frozen=True)
class RunConfig:
    env: EnvConfig
    algo: AlgoConfig | ActorCriticConfig
    seed: int
    num_seeds: int
    trajectories: int  # budget per run, trajectory form
    env_steps: int  # budget per run, actor-critic form
    sweep_p: tuple[float, ...]  # the p values of the grid
    sweep_lr: tuple[float, ...]  # the learning rates of the grid

    @property
    def seeds(self) -> range:
        return range(self.seed, self.seed + self.num_seeds)

    def static(self) -> Static | vrmpo_ac.Static:
        a = self.algo
        if isinstance(a, ActorCriticConfig):
            epochs = self.env_steps // a.epoch_steps
            if epochs < 1:
                raise ConfigError(f"budget.env_steps={self.env_steps} is below one epoch of "
                                  f"algo.epoch_steps={a.epoch_steps}")
            return vrmpo_ac.Static(**vars(a.settings), epochs=epochs,
                                   iterations=a.epoch_steps // a.settings.num_envs, horizon=self.env.horizon)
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


def _env(cfg: DictConfig) -> EnvConfig:
    name = _choice(cfg, "env.name", envs.ENVS)
    continuous = name in envs.CONTINUOUS
    policy, options = None, {}
    if not continuous:
        options = OmegaConf.to_container(cfg.env.policy, resolve=True)
        policy = _choice(cfg, "env.policy.name", policies.POLICIES)
        del options["name"]
    return EnvConfig(
        name=name,
        horizon=_number(cfg, "env.horizon", int, low=1),
        gamma=_number(cfg, "env.gamma", float, low=0.0, high=1.0, low_open=True),
        continuous=continuous,
        backend=_choice(cfg, "env.backend", envs.BACKENDS) if name in envs.MUJOCO else None,
        policy=policy,
        policy_options=options,
    )


def _form(cfg: DictConfig, env: EnvConfig) -> str:
    """algo.form, with ``auto`` resolved by the env: actor_critic on continuous actions, else trajectory."""
    form = _choice(cfg, "algo.form", (*FORMS, "auto"))
    if form == "auto":
        return "actor_critic" if env.continuous else "trajectory"
    algo = OmegaConf.select(cfg, "algo.name")
    if form == "trajectory" and env.continuous:
        raise ConfigError(f"algo={algo} is a trajectory method for discrete actions, but env={env.name} has "
                          f"continuous actions; use algo=vrmpo or algo=vrmpo_ac there")
    if form == "actor_critic" and not env.continuous:
        raise ConfigError(f"algo={algo} (Algorithm 3) needs continuous actions, but env={env.name} has "
                          f"discrete ones; use algo=vrmpo or algo=vrmpo_traj there")
    return form


def _actor_critic(cfg: DictConfig, mirror_name: str, p: float) -> ActorCriticConfig:
    num_envs = _number(cfg, "algo.num_envs", int, low=1)
    epoch_steps = _number(cfg, "algo.epoch_steps", int, low=1)
    if epoch_steps % num_envs:
        raise ConfigError(f"algo.epoch_steps={epoch_steps} must be a multiple of algo.num_envs={num_envs}")
    settings = vrmpo_ac.Settings(
        mirror=mirror_name,
        step_size=_choice(cfg, "algo.step_size", mirror.STEP_SIZES),
        num_envs=num_envs,
        memory=_number(cfg, "algo.memory", int, low=1),
        minibatch=_number(cfg, "algo.minibatch", int, low=1),
        inner_steps=_number(cfg, "algo.inner_steps", int, low=1),
        start_steps=_number(cfg, "algo.start_steps", int, low=0),
        critic_lr=_number(cfg, "algo.critic_lr", float, low=0.0, low_open=True),
        kappa=_number(cfg, "algo.kappa", float, low=0.0, high=1.0, low_open=True, high_open=True),
        exploration_std=_number(cfg, "algo.exploration_std", float, low=0.0, low_open=True),
        actor_loss=_choice(cfg, "algo.actor_loss", vrmpo_ac.ACTOR_LOSSES),
        actor_actions=_choice(cfg, "algo.actor_actions", vrmpo_ac.ACTOR_ACTIONS),
        soft_update=_choice(cfg, "algo.soft_update", vrmpo_ac.SOFT_UPDATES),
        eval_episodes=_number(cfg, "algo.eval_episodes", int, low=1),
    )
    return ActorCriticConfig(OmegaConf.select(cfg, "algo.name"), p,
                             _number(cfg, "algo.lr", float, low=0.0, low_open=True), epoch_steps, settings)


def _trajectory(cfg: DictConfig, mirror_name: str, p: float) -> AlgoConfig:
    return AlgoConfig(
        name=OmegaConf.select(cfg, "algo.name"),
        estimator=_choice(cfg, "algo.estimator.name", estimators.ESTIMATORS),
        gradient=_choice(cfg, "algo.gradient", GRADIENTS),
        mirror=mirror_name,
        p=p,
        lr=_number(cfg, "algo.lr", float, low=0.0, low_open=True),
        big_batch=_number(cfg, "algo.big_batch", int, low=1),
        batch=_number(cfg, "algo.batch", int, low=1),
        inner_steps=_number(cfg, "algo.inner_steps", int, low=0),
        epoch_output=_choice(cfg, "algo.epoch_output", EPOCH_OUTPUTS),
        step_size=_choice(cfg, "algo.step_size", mirror.STEP_SIZES),
    )


def from_hydra(cfg: DictConfig) -> RunConfig:
    """Validates the composed Hydra config and returns it as a ``RunConfig``."""
    env = _env(cfg)
    form = _form(cfg, env)
    mirror_name = _choice(cfg, "algo.mirror.name", mirror.MIRRORS)
    p = _number(cfg, "algo.mirror.p", float, low=1.0, low_open=True) if mirror_name == "lp" else 2.0
    algo = _actor_critic(cfg, mirror_name, p) if form == "actor_critic" else _trajectory(cfg, mirror_name, p)
    if mirror_name != "lp" and OmegaConf.select(cfg, "sweep.p") is not None:
        raise ConfigError(f"sweep.p needs algo/mirror=lp, but algo/mirror={mirror_name}")
    run = RunConfig(
        env=env,
        algo=algo,
        seed=_number(cfg, "seed", int, low=0),
        num_seeds=_number(cfg, "num_seeds", int, low=1),
        trajectories=_number(cfg, "budget.trajectories", int, low=1),
        env_steps=_number(cfg, "budget.env_steps", int, low=1),
        sweep_p=_grid(cfg, "sweep.p", p, low=1.0, low_open=True),
        sweep_lr=_grid(cfg, "sweep.lr", algo.lr, low=0.0, low_open=True),
    )
    run.static()  # checks the budget covers one epoch
    return run
