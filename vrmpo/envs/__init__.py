"""Environment registry: YAML names a key of ``ENVS``; ``make`` builds it."""

from __future__ import annotations

from collections.abc import Callable

from vrmpo.envs.short_corridor import ShortCorridor

ENVS: dict[str, Callable[[], object]] = {"short_corridor": ShortCorridor}


def make(name: str):
    """The registered environment ``name``."""
    if name not in ENVS:
        raise KeyError(f"unknown env {name!r}; choose from {sorted(ENVS)}")
    return ENVS[name]()
