"""The epoch-based forms of ``algo.form``: each one's ``Static``, ``make_train(static, env)`` and
per-epoch metric names (in CSV order). The trajectory form is ``vrmpo.algos.pg``."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from vrmpo.algos import off_policy, on_policy, td3, vrmpo_ac


class Form(NamedTuple):
    static: type
    make_train: Callable
    metrics: tuple[str, ...]


EPOCH_FORMS = {
    "actor_critic": Form(vrmpo_ac.Static, vrmpo_ac.make_train, off_policy.METRICS),  # Algorithm 3
    "deterministic": Form(td3.Static, td3.make_train, off_policy.METRICS),  # TD3, DDPG
    "on_policy": Form(on_policy.Static, on_policy.make_train, on_policy.METRICS),  # PPO, TRPO
}
