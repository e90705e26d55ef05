"""A grid of runs split across the devices of one host: ``Program.init`` and ``Program.chunk`` under
``jax.shard_map``, each device advancing its own slice of the grid's members.

The runs of a grid never interact, so the split needs no communication. The
results are one device's up to rounding: XLA optimises a program partitioned
over several devices differently, so trained networks round differently (the
Short Corridor's linear policy is bitwise the same; tests/test_sharding.py). A grid
of G members on n devices is padded to a multiple of n by repeating its last
member (same key, same hyper-parameters: a copy that is never reported);
checkpoints and CSVs hold the first G only, so a run saved on n devices resumes
on any other number.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
from jax.sharding import AxisType, Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from vrmpo.algos import loop
from vrmpo.config import ConfigError

AXIS = "grid"
MEMBERS = P(AXIS)  # a leaf with a leading [G] axis, split across the mesh
STATE = loop.State(MEMBERS, MEMBERS, MEMBERS, MEMBERS, P())  # State.epoch is the same on every device


@dataclass(frozen=True)
class Split:
    """G runs on a mesh of n devices, padded to ``padded`` = n * ceil(G / n)."""

    mesh: Mesh
    members: int  # G

    @property
    def devices(self) -> int:
        return self.mesh.size

    @property
    def padded(self) -> int:
        return -(-self.members // self.devices) * self.devices

    @property
    def platform(self) -> str:
        return self.mesh.devices.flat[0].platform  # cpu, gpu, tpu

    def describe(self) -> str:
        """E.g. 'on 4 cpu devices (6 runs padded to 8)'."""
        plural = "s" if self.devices > 1 else ""
        pad = f" ({self.members} runs padded to {self.padded})" if self.padded > self.members else ""
        return f"on {self.devices} {self.platform} device{plural}{pad}"

    def pad(self, tree):
        """A tree of [G, ...] leaves as [padded, ...], split across the mesh."""
        extra = self.padded - self.members
        padded = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], extra, axis=0)]), tree)
        return jax.device_put(padded, NamedSharding(self.mesh, MEMBERS))

    def pad_state(self, state: loop.State) -> loop.State:
        """A G-member ``State`` (e.g. restored from a checkpoint) padded and split as ``init`` makes it."""
        return state._replace(**{f: self.pad(getattr(state, f)) for f in loop.State._fields[:-1]},
                              epoch=jax.device_put(state.epoch, NamedSharding(self.mesh, P())))

    def take(self, tree):
        """The first G members of a padded tree, host or device (a ``State``'s scalar ``epoch`` is left as
        it is)."""
        return jax.tree.map(lambda x: x[:self.members] if x.ndim else x, tree)

    def init(self, program: loop.Program):
        """``program.init`` over the mesh, jitted: (keys [padded], hp [padded]) -> ``State``."""
        return jax.jit(self._map(program.init, (MEMBERS, MEMBERS), STATE))

    def chunk(self, program: loop.Program, length: int):
        """``program.chunk(length, ...)`` over the mesh, jitted: (state, hp) -> (state, metrics [padded, ...])."""
        return jax.jit(self._map(partial(program.chunk, length), (STATE, MEMBERS), (STATE, MEMBERS)))

    def _map(self, f, in_specs, out_specs):
        # check_vma=False: the algorithms' inner scans start from constants (zeros) that a varying carry
        # then replaces, which the check rejects; nothing here communicates, so there is nothing to check
        return jax.shard_map(f, mesh=self.mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False)


def split(members: int, devices: int | None) -> Split:
    """G runs over ``devices`` of the visible devices (None: all of them), never more devices than runs.
    Asking for more devices than are visible is a ``ConfigError``."""
    visible = jax.devices()
    if devices is not None and devices > len(visible):
        kind = visible[0].platform
        raise ConfigError(f"devices={devices}, but {len(visible)} {kind} device"
                          f"{'s are' if len(visible) > 1 else ' is'} visible; set devices=null to use them all")
    n = min(devices or len(visible), members)
    return Split(jax.make_mesh((n,), (AXIS,), (AxisType.Auto,), devices=visible[:n]), members)
