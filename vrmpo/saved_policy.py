"""A run's trained policies on disk: ``policy.npz`` beside ``metrics.csv``, written by every ``vrmpo-train`` run.

The file is a NumPy ``.npz`` archive read with ``allow_pickle=False``, so opening
one runs no code from it. It holds, for the G members of the seeds x p x lr grid:

- ``meta``: a 0-d string, JSON: ``format`` (``FORMAT``), the package version,
  env, algo and form, the env's sizes and action bounds (``obs_size``;
  ``action_size`` and ``action_high``, or ``num_actions``), the network widths,
  the names of the learner's leaves in order, and ``config``: the whole
  composed run config, from which ``vrmpo-eval`` rebuilds env and policy;
- ``member/seed`` [G] int64, ``member/p`` [G] and ``member/lr`` [G] float32:
  the key of each member, the rows of ``metrics.csv``;
- ``member/diverged`` [G] int32: the epoch (1-based) whose update first went
  non-finite, 0 if none; a diverged member's learner is the last finite one;
- ``member/eval_key`` [G, 2] uint32 (epoch forms): the key of the run's last
  evaluation, so that it can be repeated exactly;
- ``learner/<path>`` [G, ...]: every leaf of the learner, named by its path in
  the tree (``jax.tree_util.keystr``): the policy's parameters, and what else
  the algorithm learns: PPO/TRPO's value net and observation normaliser,
  the critics and target nets of Algorithm 3, TD3 and DDPG, the optimiser and
  estimator states (so training could go on from it).
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import jax
import numpy as np

from vrmpo.config import ConfigError
from vrmpo.results import atomic, version

POLICY_FILE = "policy.npz"
FORMAT = 1


class PolicyError(ConfigError):
    """A policy file that cannot be read as this version's format; its message is one line."""


@dataclass(frozen=True)
class Saved:
    meta: dict
    seed: np.ndarray  # [G] int64
    p: np.ndarray  # [G] float32
    lr: np.ndarray  # [G] float32
    diverged: np.ndarray  # [G] int32
    eval_key: np.ndarray | None  # [G, 2] uint32
    leaves: list[np.ndarray]  # the learner's leaves in tree order, each [G, ...]

    def __len__(self) -> int:
        return len(self.seed)


def _names(tree) -> list[str]:
    return [jax.tree_util.keystr(path) for path, _ in jax.tree_util.tree_flatten_with_path(tree)[0]]


def save(path: str | os.PathLike, meta: dict, seed, p, lr, diverged, eval_key, learner) -> Path:
    """Writes ``learner`` (leaves [G, ...]) and the members' keys to ``path`` atomically; ``meta`` gains the
    format, the version and the leaves' names."""
    leaves = [np.asarray(x) for x in jax.tree.leaves(learner)]
    names = _names(learner)
    meta = {"format": FORMAT, "version": version(), **meta, "leaves": names}
    arrays = {"meta": np.array(json.dumps(meta)), "member/seed": np.asarray(seed, np.int64),
              "member/p": np.asarray(p, np.float32), "member/lr": np.asarray(lr, np.float32),
              "member/diverged": np.asarray(diverged, np.int32)}
    if eval_key is not None:
        arrays["member/eval_key"] = np.asarray(eval_key, np.uint32)
    arrays |= {f"learner/{name}": leaf for name, leaf in zip(names, leaves)}
    with atomic(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, **arrays)
        f.flush()
        os.fsync(f.fileno())
    return Path(path)


def load(path: str | os.PathLike) -> Saved:
    """The policies in ``path``, exactly the arrays saved; a file that is not this format (a pickled payload
    among them) is a ``PolicyError``."""
    path = Path(path)
    if not path.is_file():
        raise PolicyError(f"{path.parent} has no saved policy ({POLICY_FILE}); runs made by vrmpo-train "
                          f"{version()} write one beside metrics.csv")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except ValueError as error:  # numpy's refusal of an object (pickled) array, or not an archive
        kind = "a pickled object" if "pickle" in str(error) else "no npz archive"
        raise PolicyError(f"{path} holds {kind}; a saved policy is plain arrays, and this file is refused "
                          f"unread") from None
    except (OSError, zipfile.BadZipFile, EOFError) as error:
        raise PolicyError(f"{path} cannot be read as a saved policy ({type(error).__name__}: {error})") from None
    try:
        meta = json.loads(str(arrays["meta"]))
        fmt = meta.get("format")
    except (KeyError, ValueError, AttributeError):
        raise PolicyError(f"{path} is not a saved policy: it has no meta entry") from None
    if fmt != FORMAT:
        raise PolicyError(f"{path} is a saved policy of format {fmt} (vrmpo {meta.get('version', '?')}); "
                          f"this vrmpo {version()} reads format {FORMAT}")
    try:
        leaves = [arrays[f"learner/{name}"] for name in meta["leaves"]]
        members = [arrays[f"member/{k}"] for k in ("seed", "p", "lr", "diverged")]
    except KeyError as error:
        raise PolicyError(f"{path} lacks the entry {error.args[0]}; the file is incomplete") from None
    return Saved(meta, *members, arrays.get("member/eval_key"), leaves)


def restore(saved: Saved, template, where: str | os.PathLike):
    """The learner of ``saved`` in the tree of ``template`` (abstract leaves [G, ...], e.g. of
    ``jax.eval_shape``), checked leaf by leaf: names, shapes and dtypes."""
    names, (expected, treedef) = _names(template), jax.tree.flatten(template)
    if names != saved.meta["leaves"]:
        raise PolicyError(f"{where} holds a learner with other parts than env={saved.meta['env']} "
                          f"algo={saved.meta['algo']} builds now; it was saved by vrmpo {saved.meta['version']}")
    for name, want, have in zip(names, expected, saved.leaves):
        if have.shape != want.shape or have.dtype != want.dtype:
            raise PolicyError(f"{where}: learner{name} is {have.dtype}{list(have.shape)} where the run's config "
                              f"builds {want.dtype}{list(want.shape)}")
    return jax.tree.unflatten(treedef, saved.leaves)
