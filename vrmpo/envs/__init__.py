"""Environment registry: YAML names a key of ``ENVS``; ``make`` builds it.

Discrete-action envs have ``num_actions``; those in ``CONTINUOUS`` have
``action_size`` and ``action_high`` (actions in [-high, high]). Classic control
and MuJoCo envs have a flat observation of ``obs_size``.
brax (or gymnasium's MuJoCo envs, with ``backend=gymnasium``) is imported only when
a MuJoCo task is made, since importing it is slow.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from collections.abc import Callable
from functools import partial

from vrmpo.envs.classic_control import GymnaxEnv
from vrmpo.envs.random_mdp import RandomMDP
from vrmpo.envs.short_corridor import ShortCorridor


def _mujoco(name: str, backend: str = "mjx", horizon: int = 1000):
    if backend == "gymnasium":
        from vrmpo.envs.gymnasium_mujoco import GymnasiumEnv

        return GymnasiumEnv(name, horizon)
    # mujoco.mjx prints that its optional warp backend is missing; brax warns it is unmaintained.
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Brax System", category=UserWarning)
        from vrmpo.envs.mjx import BraxEnv

        return BraxEnv(name, backend)


BRAX_BACKENDS = ("mjx", "generalized", "positional", "spring")  # see vrmpo.envs.mjx
BACKENDS = (*BRAX_BACKENDS, "gymnasium")
HOST_BACKENDS = frozenset({"gymnasium"})  # stepped on the host (vrmpo.envs.gymnasium_mujoco)
MUJOCO = ("hopper", "walker2d", "halfcheetah", "reacher", "inverted_pendulum", "inverted_double_pendulum")

EXACT = frozenset({"short_corridor", "random_mdp"})  # closed-form J(theta) under the linear softmax policy
CONTINUOUS = frozenset({"pendulum", *MUJOCO})
ON_POLICY = frozenset({"cartpole", "acrobot", "mountain_car", *CONTINUOUS})  # PPO and TRPO's envs

ENVS: dict[str, Callable[..., object]] = {
    "short_corridor": ShortCorridor,
    "random_mdp": RandomMDP,
    "cartpole": partial(GymnaxEnv, "CartPole-v1"),
    "acrobot": partial(GymnaxEnv, "Acrobot-v1"),
    "mountain_car": partial(GymnaxEnv, "MountainCar-v0"),
    "pendulum": partial(GymnaxEnv, "Pendulum-v1"),
    **{name: partial(_mujoco, name) for name in MUJOCO},
}


def backend(env_config) -> str:
    """The simulator a run used, for the CSV: brax's backend for MuJoCo tasks, else gymnax or jax."""
    if env_config.backend is not None:
        return env_config.backend
    return "jax" if env_config.name in ("short_corridor", "random_mdp") else "gymnax"


def make(name: str, **options):
    """The registered environment ``name``; ``options`` (e.g. ``backend``) go to its constructor."""
    if name not in ENVS:
        raise KeyError(f"unknown env {name!r}; choose from {sorted(ENVS)}")
    return ENVS[name](**options)
