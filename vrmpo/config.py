"""The Hydra config, converted once into frozen, validated dataclasses.

Every check raises ``ConfigError`` with one line naming the key, the value and
what is allowed; nothing here writes back into the Hydra config.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from vrmpo import envs, estimators, mirror, policies
from vrmpo.algos import on_policy, ppo, td3, trpo, vrmpo_ac
from vrmpo.algos.forms import EPOCH_FORMS
from vrmpo.algos.pg import EPOCH_OUTPUTS, Static
from vrmpo.rollout import GRADIENTS

# algo.form: the loop and the keys an algorithm reads. "auto" (algo=vrmpo) picks trajectory or
# actor_critic by the env's action space.
FORMS = ("trajectory", "actor_critic", "deterministic", "on_policy")
UPDATES = {"ppo": ppo.Settings, "trpo": trpo.Settings}  # algo.update.name of the on_policy form


class ConfigError(ValueError):
    """A bad config value; its message is one line for the user."""


@dataclass(frozen=True)
class EnvConfig:
    name: str
    horizon: int
    gamma: float
    continuous: bool
    backend: str | None  # MuJoCo tasks only: brax's (mjx, generalized, ...) or gymnasium
    policy: str | None  # discrete-action envs only
    policy_options: dict[str, Any]

    @property
    def options(self) -> dict[str, Any]:
        """Keyword arguments of ``vrmpo.envs.make``."""
        if self.backend in envs.HOST_BACKENDS:
            return {"backend": self.backend, "horizon": self.horizon}
        return {} if self.backend is None else {"backend": self.backend}


@dataclass(frozen=True)
class AlgoConfig:
    """The trajectory form (Algorithms 1 and 2, and REINFORCE/VPG)."""

    name: str
    estimator: str
    estimator_options: tuple[tuple[str, float], ...]  # algo.estimator.<option> of estimators.SPECS
    refresh_prob: float | None  # algo.estimator.refresh_prob, for estimators that flip a coin (PAGE-PG)
    gradient: str
    mirror: str
    p: float  # 2.0 for the Euclidean map
    lr: float
    big_batch: int
    batch: int
    inner_steps: int
    epoch_output: str
    step_size: str
    diagnostics: bool  # the exact per-iteration diagnostics (pg.DIAGNOSTICS); needs a closed-form J
    form: str = "trajectory"


@dataclass(frozen=True)
class EpochAlgoConfig:
    """An algorithm run in epochs of env steps: VRMPO's Algorithm 3 (form actor_critic), TD3/DDPG
    (deterministic) or PPO/TRPO (on_policy); ``settings`` is that module's ``Settings``."""

    name: str
    form: str
    p: float | None  # the l_p exponent; None where there is no mirror map
    lr: float | None  # None for TRPO, whose step is set by its KL bound
    epoch_steps: int
    settings: vrmpo_ac.Settings | td3.Settings | on_policy.Settings


@dataclass(frozen=True)
class RunConfig:
    env: EnvConfig
    algo: AlgoConfig | EpochAlgoConfig
    seed: int
    num_seeds: int
    trajectories: int  # budget per run, trajectory form
    env_steps: int  # budget per run, actor-critic form
    sweep_p: tuple[float, ...]  # the p values of the grid
    sweep_lr: tuple[float, ...]  # the learning rates of the grid
    chunks: int  # checkpoint.chunks: compiled pieces of the run
    checkpoint_every: int  # checkpoint.every: chunks between saves; 0 never
    resume: bool
    devices: int | None  # the grid is split across this many of the visible devices; None: all of them
    key: str  # sha256 of the whole composed config but resume and checkpoint.every: what identifies a result
    composed: str  # the whole composed config, resolved, as JSON: what rebuilds this run (vrmpo-eval)

    @property
    def seeds(self) -> range:
        return range(self.seed, self.seed + self.num_seeds)

    def static(self):
        """The algorithm's ``Static``: pg's, or the epoch form's (``EPOCH_FORMS``)."""
        a = self.algo
        if isinstance(a, EpochAlgoConfig):
            epochs = self.env_steps // a.epoch_steps
            if epochs < 1:
                raise ConfigError(f"budget.env_steps={self.env_steps} is below one epoch of "
                                  f"algo.epoch_steps={a.epoch_steps}")
            start = getattr(a.settings, "start_steps", 0)  # the off-policy forms' uniform-random warm-up
            if self.env_steps <= start:
                raise ConfigError(f"budget.env_steps={self.env_steps} is not above algo.start_steps={start}: "
                                  f"the run would only take random actions and never learn")
            return EPOCH_FORMS[a.form].static(**vars(a.settings), epochs=epochs, horizon=self.env.horizon,
                                              iterations=a.epoch_steps // a.settings.steps_per_iteration)
        per_epoch = a.big_batch + a.inner_steps * a.batch
        epochs = self.trajectories // per_epoch
        if epochs < 1:
            raise ConfigError(
                f"budget.trajectories={self.trajectories} is below one epoch of {per_epoch} trajectories "
                f"(algo.big_batch + algo.inner_steps * algo.batch)")
        return Static(a.estimator, a.estimator_options, _nan(a.refresh_prob), a.gradient, a.mirror, epochs,
                      a.big_batch, a.batch, a.inner_steps, a.epoch_output, self.env.horizon, a.step_size,
                      a.diagnostics)


_READS: ContextVar[set[str] | None] = ContextVar("reads", default=None)  # the keys from_hydra has read


def _select(cfg: DictConfig, key: str):
    """``cfg``'s value at ``key`` (None if absent), noted as read."""
    if (reads := _READS.get()) is not None:
        reads.add(key)
    return OmegaConf.select(cfg, key)


def _unread(given: Sequence[str], reads: set[str], env: EnvConfig, algo) -> None:
    """Refuses a key set on the command line that nothing reads (``+algo.foo=1``, or a key of the other form
    of algo=vrmpo), which would otherwise be ignored without a word."""
    for key in given:
        if key in reads or any(key.startswith(f"{r}.") for r in reads):
            continue
        head = key.rsplit(".", 1)[0] if "." in key else ""
        known = sorted(r.removeprefix(f"{head}.") for r in reads if head and r.startswith(f"{head}.")
                       and "." not in r.removeprefix(f"{head}."))
        there = f"; the {head} keys it reads are {', '.join(known)}" if known else ""
        raise ConfigError(f"{key} is not used by algo={algo.name} ({algo.form} form) on env={env.name}{there}")


def _nan(value: float | None) -> float:
    """The grid's value of an absent hyper-parameter (p without a mirror map, TRPO's lr): NaN."""
    return float("nan") if value is None else value


def _describe(value) -> str:
    return repr(value) if isinstance(value, str) else str(value)


def _number(cfg: DictConfig, key: str, kind: type, low=None, high=None, low_open=False,
            high_open=False, value=None):
    """cfg[key] as ``kind`` (int or float; finite), checked against [low, high] (open ends as flagged).
    Each message names the key, the allowed range and the value."""
    value = _select(cfg, key) if value is None else value
    allowed = _allowed(low, high, low_open, high_open)
    is_number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is int and not (is_number and float(value).is_integer()):
        raise ConfigError(f"{key} must be an integer{allowed}, got {_describe(value)}")
    if kind is float and not is_number:
        raise ConfigError(f"{key} must be a number{allowed}, got {_describe(value)}")
    if kind is float and not math.isfinite(value):
        raise ConfigError(f"{key} must be a finite number{allowed}, got {value}")
    value = kind(value)
    if (low is not None and (value < low or (low_open and value == low))) or (
            high is not None and (value > high or (high_open and value == high))):
        raise ConfigError(f"{key} must be{allowed}, got {value}")
    return value


def _allowed(low, high, low_open, high_open) -> str:
    """The range for a message: ' >= 1', ' in (0.0, 1.0]', ... ('' without bounds)."""
    if low is not None and high is not None:
        return f" in {'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
    if low is not None:
        return f" {'>' if low_open else '>='} {low}"
    return "" if high is None else f" {'<' if high_open else '<='} {high}"


def _choice(cfg: DictConfig, key: str, allowed) -> str:
    value = _select(cfg, key)
    if value not in allowed:
        raise ConfigError(f"{key}={_describe(value)} is unknown; choose from {', '.join(sorted(allowed))}")
    return value


def _grid(cfg: DictConfig, key: str, default: float, **bounds) -> tuple[float, ...]:
    values = _select(cfg, key)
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
        options = OmegaConf.to_container(_select(cfg, "env.policy"), resolve=True)
        policy = _choice(cfg, "env.policy.name", policies.POLICIES)
        del options["name"]
    if name not in envs.MUJOCO and "backend" in cfg.env:
        raise ConfigError(f"env.backend: env={name} has one simulator; env.backend picks that of the MuJoCo tasks "
                          f"({', '.join(envs.MUJOCO)})")
    backend = _choice(cfg, "env.backend", envs.BACKENDS) if name in envs.MUJOCO else None
    if backend == "gymnasium":
        _gymnasium_twin(name)
    return EnvConfig(
        name=name,
        horizon=_number(cfg, "env.horizon", int, low=1),
        gamma=_number(cfg, "env.gamma", float, low=0.0, high=1.0, low_open=True),
        continuous=continuous,
        backend=backend,
        policy=policy,
        policy_options=options,
    )


def _gymnasium_twin(name: str) -> None:
    """Refuses env.backend=gymnasium where gymnasium's MuJoCo envs are missing or lack the task."""
    try:
        import gymnasium
        import gymnasium.envs.mujoco
    except ImportError as error:
        raise ConfigError(f"env.backend=gymnasium needs gymnasium's MuJoCo envs, which failed to import "
                          f"({error}); install them with pip install 'gymnasium[mujoco]'") from None
    from vrmpo.envs.gymnasium_mujoco import IDS

    try:
        gymnasium.spec(IDS[name])
    except gymnasium.error.Error as error:
        raise ConfigError(f"env.backend=gymnasium: gymnasium {gymnasium.__version__} does not know {IDS[name]} "
                          f"({error})") from None


def _form(cfg: DictConfig, env: EnvConfig) -> str:
    """algo.form, with ``auto`` resolved by the env: actor_critic on continuous actions, else trajectory."""
    form = _choice(cfg, "algo.form", (*FORMS, "auto"))
    if form == "auto":
        return "actor_critic" if env.continuous else "trajectory"
    algo = _select(cfg, "algo.name")
    if form == "trajectory" and env.continuous:
        raise ConfigError(f"algo={algo} is a trajectory method for discrete actions, but env={env.name} has "
                          f"continuous actions; use algo=vrmpo or algo=vrmpo_ac there")
    if form == "actor_critic" and not env.continuous:
        raise ConfigError(f"algo={algo} (Algorithm 3) needs continuous actions, but env={env.name} has "
                          f"discrete ones; use algo=vrmpo or algo=vrmpo_traj there")
    if form == "deterministic" and not env.continuous:
        raise ConfigError(f"algo={algo} has a deterministic actor for continuous actions, but env={env.name} "
                          f"has discrete ones; use algo=ppo or algo=trpo there")
    if form == "on_policy" and env.name not in envs.ON_POLICY:
        raise ConfigError(f"algo={algo} runs on {', '.join(sorted(envs.ON_POLICY))}, not env={env.name}")
    return form


def _epoch_algo(cfg: DictConfig, form: str, settings, p: float | None = None,
                lr: float | None = None) -> EpochAlgoConfig:
    algo = EpochAlgoConfig(_select(cfg, "algo.name"), form, p, lr,
                           _number(cfg, "algo.epoch_steps", int, low=1), settings)
    unit = settings.steps_per_iteration
    if algo.epoch_steps % unit:
        per = "algo.num_envs * algo.rollout_steps" if form == "on_policy" else "algo.num_envs"
        raise ConfigError(f"algo.epoch_steps={algo.epoch_steps} must be a multiple of {per}={unit}")
    return algo


def _lr(cfg: DictConfig) -> float:
    return _number(cfg, "algo.lr", float, low=0.0, low_open=True)


def _off_policy(cfg: DictConfig) -> dict[str, object]:
    """The keys of ``off_policy.Settings``, shared by Algorithm 3 and TD3/DDPG."""
    return {
        "num_envs": _number(cfg, "algo.num_envs", int, low=1),
        "memory": _number(cfg, "algo.memory", int, low=1),
        "minibatch": _number(cfg, "algo.minibatch", int, low=1),
        "start_steps": _number(cfg, "algo.start_steps", int, low=0),
        "updates": _number(cfg, "algo.updates", int, low=1),
        "eval_episodes": _number(cfg, "algo.eval_episodes", int, low=1),
        "hidden": _hidden(cfg),
    }


def _actor_critic(cfg: DictConfig, mirror_name: str, p: float) -> EpochAlgoConfig:
    settings = vrmpo_ac.Settings(
        mirror=mirror_name,
        step_size=_choice(cfg, "algo.step_size", mirror.STEP_SIZES),
        inner_steps=_number(cfg, "algo.inner_steps", int, low=1),
        critic_lr=_number(cfg, "algo.critic_lr", float, low=0.0, low_open=True),
        kappa=_number(cfg, "algo.kappa", float, low=0.0, high=1.0, low_open=True, high_open=True),
        exploration_std=_number(cfg, "algo.exploration_std", float, low=0.0, low_open=True),
        actor_loss=_choice(cfg, "algo.actor_loss", vrmpo_ac.ACTOR_LOSSES),
        actor_actions=_choice(cfg, "algo.actor_actions", vrmpo_ac.ACTOR_ACTIONS),
        soft_update=_choice(cfg, "algo.soft_update", vrmpo_ac.SOFT_UPDATES),
        **_off_policy(cfg),
    )
    return _epoch_algo(cfg, "actor_critic", settings, p, _lr(cfg))


def _deterministic(cfg: DictConfig) -> EpochAlgoConfig:
    settings = td3.Settings(
        critics=_number(cfg, "algo.critics", int, low=1, high=2),
        policy_noise=_number(cfg, "algo.policy_noise", float, low=0.0),
        noise_clip=_number(cfg, "algo.noise_clip", float, low=0.0),
        policy_delay=_number(cfg, "algo.policy_delay", int, low=1),
        tau=_number(cfg, "algo.tau", float, low=0.0, high=1.0, low_open=True),
        exploration_noise=_number(cfg, "algo.exploration_noise", float, low=0.0),
        **_off_policy(cfg),
    )
    return _epoch_algo(cfg, "deterministic", settings, lr=_lr(cfg))


def _update(cfg: DictConfig, batch: int):
    """algo.update: PPO's or TRPO's policy-step settings."""
    name = _choice(cfg, "algo.update.name", UPDATES)
    if name == "ppo":
        update = ppo.Settings(
            clip=_number(cfg, "algo.update.clip", float, low=0.0, low_open=True),
            epochs=_number(cfg, "algo.update.epochs", int, low=1),
            minibatches=_number(cfg, "algo.update.minibatches", int, low=1),
            entropy_coef=_number(cfg, "algo.update.entropy_coef", float, low=0.0),
            max_grad_norm=_number(cfg, "algo.update.max_grad_norm", float, low=0.0, low_open=True),
        )
        if batch % update.minibatches:
            raise ConfigError(f"algo.update.minibatches={update.minibatches} must divide the batch "
                              f"algo.num_envs * algo.rollout_steps = {batch}")
        return update
    return trpo.Settings(
        max_kl=_number(cfg, "algo.update.max_kl", float, low=0.0, low_open=True),
        damping=_number(cfg, "algo.update.damping", float, low=0.0),
        cg_iters=_number(cfg, "algo.update.cg_iters", int, low=1),
        backtrack_iters=_number(cfg, "algo.update.backtrack_iters", int, low=1),
        backtrack_coeff=_number(cfg, "algo.update.backtrack_coeff", float, low=0.0, high=1.0, low_open=True,
                                high_open=True),
    )


def _hidden(cfg: DictConfig) -> tuple[int, ...]:
    values = _select(cfg, "algo.hidden")
    if not isinstance(values, ListConfig) or len(values) == 0:
        raise ConfigError(f"algo.hidden must be a non-empty list of layer widths such as [400,300], "
                          f"got {_describe(values)}")
    return tuple(_number(cfg, f"algo.hidden[{i}]", int, low=1, value=v) for i, v in enumerate(values))


def _on_policy(cfg: DictConfig) -> EpochAlgoConfig:
    num_envs = _number(cfg, "algo.num_envs", int, low=1)
    rollout_steps = _number(cfg, "algo.rollout_steps", int, low=1)
    batch = num_envs * rollout_steps
    value_minibatches = _number(cfg, "algo.value_minibatches", int, low=1)
    if batch % value_minibatches:
        raise ConfigError(f"algo.value_minibatches={value_minibatches} must divide the batch "
                          f"algo.num_envs * algo.rollout_steps = {batch}")
    update = _update(cfg, batch)
    settings = on_policy.Settings(
        update=update,
        num_envs=num_envs,
        rollout_steps=rollout_steps,
        hidden=_hidden(cfg),
        gae_lambda=_number(cfg, "algo.gae_lambda", float, low=0.0, high=1.0),
        value_lr=_number(cfg, "algo.value_lr", float, low=0.0, low_open=True),
        value_epochs=_number(cfg, "algo.value_epochs", int, low=1),
        value_minibatches=value_minibatches,
        normalize_observations=_flag(cfg, "algo.normalize_observations"),
        init_log_std=_number(cfg, "algo.init_log_std", float),
        eval_episodes=_number(cfg, "algo.eval_episodes", int, low=1),
    )
    return _epoch_algo(cfg, "on_policy", settings, lr=_lr(cfg) if isinstance(update, ppo.Settings) else None)


def _flag(cfg: DictConfig, key: str) -> bool:
    value = _select(cfg, key)
    if not isinstance(value, bool):
        raise ConfigError(f"{key} must be true or false, got {_describe(value)}")
    return value


def _trajectory(cfg: DictConfig, mirror_name: str, p: float) -> AlgoConfig:
    name = _choice(cfg, "algo.estimator.name", estimators.ESTIMATORS)
    spec = estimators.SPECS[name]
    return AlgoConfig(
        name=_select(cfg, "algo.name"),
        estimator=name,
        estimator_options=tuple((k, _number(cfg, f"algo.estimator.{k}", float, low=0.0, high=1.0))
                                for k in spec.options),
        refresh_prob=(_number(cfg, "algo.estimator.refresh_prob", float, low=0.0, high=1.0, low_open=True)
                      if spec.coin else None),
        gradient=_choice(cfg, "algo.gradient", GRADIENTS),
        mirror=mirror_name,
        p=p,
        lr=_number(cfg, "algo.lr", float, low=0.0, low_open=True),
        big_batch=_number(cfg, "algo.big_batch", int, low=1),
        batch=_number(cfg, "algo.batch", int, low=1),
        inner_steps=_inner_steps(cfg, name),
        epoch_output=_choice(cfg, "algo.epoch_output", EPOCH_OUTPUTS),
        step_size=_choice(cfg, "algo.step_size", mirror.STEP_SIZES),
        diagnostics=_flag(cfg, "diagnostics"),
    )


# Estimators that correct G only at the inner steps of an epoch (Algorithm 2, lines 5-7): with
# algo.inner_steps = m - 1 = 0 every iteration is a fresh big batch, G is never corrected and the run is
# plain big-batch mirror descent, so they need m >= 2. VPG, REINFORCE and MPO (monte_carlo, running_mean:
# one batch per iteration) and single-loop storm_pg (its recursion also runs across big batches) take 0.
INNER_STEP_ESTIMATORS = frozenset({"recursive", "svrpg", "srvr_pg", "hapg", "page_pg"})


def _inner_steps(cfg: DictConfig, estimator: str) -> int:
    """algo.inner_steps = m - 1 of the trajectory form: >= 1 for INNER_STEP_ESTIMATORS, else >= 0."""
    needs_one = estimator in INNER_STEP_ESTIMATORS
    try:
        return _number(cfg, "algo.inner_steps", int, low=1 if needs_one else 0)
    except ConfigError as error:
        if not needs_one:
            raise
        raise ConfigError(f"{error} (algo/estimator={estimator} corrects its estimate only at inner steps, "
                          f"so m - 1 >= 1)") from None


def _algo(cfg: DictConfig, form: str) -> AlgoConfig | EpochAlgoConfig:
    if form == "deterministic":
        return _deterministic(cfg)
    if form == "on_policy":
        return _on_policy(cfg)
    mirror_name = _choice(cfg, "algo.mirror.name", mirror.MIRRORS)
    p = _number(cfg, "algo.mirror.p", float, low=1.0, low_open=True) if mirror_name == "lp" else 2.0
    if mirror_name != "lp" and _select(cfg, "sweep.p") is not None:
        raise ConfigError(f"sweep.p needs algo/mirror=lp, but algo/mirror={mirror_name}")
    return _actor_critic(cfg, mirror_name, p) if form == "actor_critic" else _trajectory(cfg, mirror_name, p)


def config_key(cfg: DictConfig) -> str:
    """The identity of a run's results: a hash of the whole composed config (every key that can change
    them), leaving out ``resume``, ``checkpoint.every`` and ``devices``, which cannot (``vrmpo.shard``)."""
    tree = OmegaConf.to_container(cfg, resolve=True)
    tree.pop("resume", None)
    tree.pop("devices", None)
    tree.get("checkpoint", {}).pop("every", None)
    return hashlib.sha256(json.dumps(tree, sort_keys=True, default=str).encode()).hexdigest()


def from_hydra(cfg: DictConfig, given: Sequence[str] = ()) -> RunConfig:
    """Validates the composed Hydra config and returns it as a ``RunConfig``. ``given``: the keys set on the
    command line (not config groups); one that nothing reads is a ``ConfigError``."""
    reads: set[str] = set()
    token = _READS.set(reads)
    try:
        run = _run_config(cfg)
    finally:
        _READS.reset(token)
    _unread(given, reads, run.env, run.algo)
    return run


def _devices(cfg: DictConfig, env: EnvConfig) -> int | None:
    devices = None if _select(cfg, "devices") is None else _number(cfg, "devices", int, low=1)
    if env.backend in envs.HOST_BACKENDS:
        if devices not in (None, 1):
            raise ConfigError(f"devices={devices}: env.backend={env.backend} steps its envs in this process, so the "
                              f"grid runs on one device; leave devices out")
        return 1
    return devices


def _run_config(cfg: DictConfig) -> RunConfig:
    env = _env(cfg)
    algo = _algo(cfg, _form(cfg, env))
    if _flag(cfg, "diagnostics") and (algo.form != "trajectory" or env.name not in envs.EXACT
                                      or env.policy != "linear_softmax"):
        raise ConfigError(f"diagnostics=true needs a trajectory algorithm on an env with a closed-form J and "
                          f"env.policy=linear_softmax ({', '.join(sorted(envs.EXACT))}), not "
                          f"env={env.name} algo={algo.name}")
    name = algo.name
    if algo.p is None and _select(cfg, "sweep.p") is not None:
        raise ConfigError(f"sweep.p needs a mirror map, and algo={name} has none")
    if algo.lr is None and _select(cfg, "sweep.lr") is not None:
        raise ConfigError(f"sweep.lr: algo={name} has no learning rate (its step is set by algo.update.max_kl)")
    run = RunConfig(
        env=env,
        algo=algo,
        seed=_number(cfg, "seed", int, low=0),
        num_seeds=_number(cfg, "num_seeds", int, low=1),
        # both budgets count as read: a sweep across forms may set both
        trajectories=_number(cfg, "budget.trajectories", int, low=1),
        env_steps=_number(cfg, "budget.env_steps", int, low=1),
        sweep_p=_grid(cfg, "sweep.p", _nan(algo.p), low=1.0, low_open=True),
        sweep_lr=_grid(cfg, "sweep.lr", _nan(algo.lr), low=0.0, low_open=True),
        chunks=_number(cfg, "checkpoint.chunks", int, low=1),
        checkpoint_every=_number(cfg, "checkpoint.every", int, low=0),
        resume=_flag(cfg, "resume"),
        devices=_devices(cfg, env),
        key=config_key(cfg),
        composed=json.dumps(OmegaConf.to_container(cfg, resolve=True), sort_keys=True),
    )
    run.static()  # checks the budget covers one epoch
    return run
