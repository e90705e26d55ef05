"""A grid's whole training state on disk, with orbax: what ``checkpoint.every`` saves and ``resume=true``
reads back.

A checkpoint holds every leaf of the ``loop.State`` (parameters, optimiser and
estimator states, replay memory, env states, the epoch keys, the divergence
marks) and the metrics of the chunks run so far, under a directory named by the
config's key. Zero-size leaves (brax's MJX states hold dozens of shape-(0,)
arrays), which orbax refuses to write, are left out and rebuilt on restore from
the dtype and shape recorded in the metadata: that is all they hold. orbax writes
each save to a temporary directory and renames it when complete, so a run killed
mid-save leaves the previous checkpoint intact.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp

from vrmpo.algos import loop
from vrmpo.config import ConfigError

DIRECTORY = ".checkpoints"  # under the run dir, or the sweep dir of a multirun


def _is_key(x) -> bool:
    return jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


class Checkpoints:
    """The checkpoints of the run whose config has the sha256 ``key``, under ``root/.checkpoints``."""

    def __init__(self, root: str | Path, key: str):
        self.key = key
        self.path = Path(root).resolve() / DIRECTORY / key[:16]
        self._manager = None

    def _open(self) -> ocp.CheckpointManager:
        if self._manager is None:
            options = ocp.CheckpointManagerOptions(max_to_keep=1, enable_async_checkpointing=False)
            self._manager = ocp.CheckpointManager(self.path, options=options)
        return self._manager

    def save(self, chunks: int, state: loop.State, metrics: dict[str, np.ndarray]) -> None:
        """Saves ``state`` after ``chunks`` chunks, with the metrics so far (each [G, epochs done, ...])."""
        # on the host: a grid split across devices is saved as one array per leaf (vrmpo.shard)
        leaves = [np.asarray(jax.random.key_data(x) if _is_key(x) else x) for x in jax.tree.leaves(state)]
        kept = {str(i): leaf for i, leaf in enumerate(leaves) if leaf.size}
        meta = {"key": self.key, "chunks": chunks, "metrics": sorted(metrics),
                "empty": {str(i): [str(leaf.dtype), list(leaf.shape)] for i, leaf in enumerate(leaves)
                          if not leaf.size}}
        self._open().save(chunks, args=ocp.args.Composite(
            state=ocp.args.StandardSave({"leaves": kept, "metrics": metrics}), meta=ocp.args.JsonSave(meta)))
        self._open().wait_until_finished()

    def restore(self, template: loop.State) -> tuple[int, loop.State, dict[str, np.ndarray]] | None:
        """(chunks done, state, metrics so far) of the latest checkpoint, or None if there is none.

        ``template`` (e.g. ``jax.eval_shape`` of ``Program.init``) gives the
        tree, shapes and dtypes; a checkpoint that does not match it is refused.
        """
        if not self.path.is_dir():
            return None
        manager = self._open()
        step = manager.latest_step()
        if step is None:
            return None
        meta = manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore())).meta
        saved = manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore())).state
        expected, treedef = jax.tree.flatten(template)
        kept, empty = saved.get("leaves", {}), meta.get("empty", {})
        if meta.get("key") != self.key or sorted(int(i) for i in [*kept, *empty]) != list(range(len(expected))):
            raise ConfigError(f"the checkpoint at {self.path} is not this config's; delete it or set resume=false")
        restored = []
        for i, want in enumerate(expected):
            if str(i) in empty:
                dtype, shape = empty[str(i)]
                have = np.zeros(shape, np.dtype(dtype))
            else:
                have = np.asarray(kept[str(i)])
            if _is_key(want):
                have = jax.random.wrap_key_data(have)  # the default impl, as Grid.keys makes them
            if have.shape != want.shape or have.dtype != want.dtype:
                raise ConfigError(f"the checkpoint at {self.path} holds a {have.dtype}{list(have.shape)} where "
                                  f"this config has {want.dtype}{list(want.shape)}; delete it or set resume=false")
            restored.append(have)
        metrics = {k: np.asarray(v) for k, v in saved["metrics"].items()}
        return meta["chunks"], jax.tree.unflatten(treedef, restored), metrics

    def clear(self) -> None:
        """Deletes the checkpoints (the run's results are complete, or it starts afresh)."""
        self._manager = None
        shutil.rmtree(self.path, ignore_errors=True)
        try:
            self.path.parent.rmdir()  # .checkpoints/, once no other config's is left there
        except OSError:
            pass
