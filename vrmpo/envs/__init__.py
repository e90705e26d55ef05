"""Environment registry: YAML names a key of ``ENVS``; ``make`` builds it."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from vrmpo.envs.classic_control import GymnaxEnv
from vrmpo.envs.short_corridor import ShortCorridor

ENVS: dict[str, Callable[[], object]] = {
    "short_corridor": ShortCorridor,
    "cartpole": partial(GymnaxEnv, "CartPole-v1"),
    "acrobot": partial(GymnaxEnv, "Acrobot-v1"),
    "mountain_car": partial(GymnaxEnv, "MountainCar-v0"),
}


def make(name: str):
    """The registered environment ``name``."""
    if name not in ENVS:
        raise KeyError(f"unknown env {name!r}; choose from {sorted(ENVS)}")
    return ENVS[name]()
