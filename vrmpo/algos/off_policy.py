"""The off-policy epoch loop shared by Algorithm 3 (``vrmpo_ac``), TD3 and DDPG (``td3``).

Iteration i is one step of ``num_envs`` envs with the agent's exploring
action (uniform in [-1, 1]^A during the first ``start_steps`` env steps), the
transitions go into the replay memory D, and after the warm-up ``updates``
``agent.learn`` calls follow (one in the paper and sfujim/TD3; more keep the
updates per env step when many envs step at once, as brax's
``grad_updates_per_step``). An epoch is ``iterations`` iterations, then
``eval_episodes`` deterministic episodes of ``agent.act``.

An algorithm's ``Settings`` extends ``off_policy.Settings``, and its ``Static``
is ``(Settings, loop.Schedule)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from vrmpo import episodes, replay
from vrmpo.algos import loop

METRICS = ("train_return_mean", "train_episodes", "eval_return_mean", "eval_length_mean", "critic_loss",
           "q_mean")  # per epoch, in CSV order


@dataclass(frozen=True)
class Settings:
    """The algo.* keys of every off-policy algorithm."""

    num_envs: int  # envs stepped per iteration
    memory: int  # |D|
    minibatch: int  # N
    start_steps: int  # env steps of uniform random actions before learning
    updates: int  # agent.learn calls per iteration after the warm-up
    eval_episodes: int
    hidden: tuple[int, ...]  # ReLU layer widths of actor and critics (D.5: 400, 300)

    @property
    def steps_per_iteration(self) -> int:
        return self.num_envs


class Agent(NamedTuple):
    """An off-policy learner; actions are in [-1, 1]^A and scaled to the env's bounds by the loop."""

    init: Callable[[jax.Array], Any]  # key -> learner state (params, optimiser states, counters)
    explore: Callable[[Any, jax.Array, jax.Array], jax.Array]  # (learner, obs [E, obs], key) -> [E, A]
    act: Callable[[Any, jax.Array], jax.Array]  # (learner, obs [n, obs]) -> deterministic [n, A]
    learn: Callable[..., tuple]  # (learner, memory, hp, key) -> (learner, critic_loss [], q_mean [])


class Carry(NamedTuple):
    learner: Any
    memory: replay.Replay
    envs: episodes.Envs


def start_iterations(static) -> int:
    """Iterations of uniform random actions: ceil(start_steps / num_envs)."""
    return -(-static.start_steps // static.num_envs)


def make_train(static, env, agent: Agent):
    """The ``loop.Program``; ``program.train(key, hparams) -> metrics``, each [K] (one per epoch).

    Metrics: ``env_steps`` (cumulative), ``train_return_mean`` and
    ``train_episodes`` of the training episodes that ended in the epoch (NaN
    mean if none did), ``eval_return_mean`` and ``eval_length_mean`` of the
    evaluation, ``critic_loss`` and ``q_mean`` averaged over the epoch's
    updates. ``program.train_grid(keys [G], hparams [G])`` gives each
    [G, K] and equals ``vmap(train)``.
    """
    high = env.action_high
    warmup = start_iterations(static)

    def act(learner, obs, key):
        del key  # deterministic
        return agent.act(learner, obs) * high

    def start(key: jax.Array, hp):
        agent_key, env_key, key = jax.random.split(key, 3)
        envs = episodes.reset(env, env_key, static.num_envs)
        memory = replay.init(static.memory, env.obs_size, env.action_size)
        return Carry(agent.init(agent_key), memory, envs), jax.random.split(key, static.epochs)

    def learn(learner, memory: replay.Replay, hp, key):
        """``updates`` calls of agent.learn; the mean critic loss and q."""
        keys = key[None] if static.updates == 1 else jax.random.split(key, static.updates)

        def one(learner, key):
            learner, critic_loss, q = agent.learn(learner, memory, hp, key)
            return learner, (critic_loss, q)

        learner, (critic_loss, q) = jax.lax.scan(one, learner, keys)
        return learner, jnp.mean(critic_loss), jnp.mean(q)

    def iteration(carry: Carry, hp, key, i):
        """One step of every env, then (after the warm-up) the updates. ``i``: the iteration index."""
        act_key, env_key, learn_key = jax.random.split(key, 3)
        explored = agent.explore(carry.learner, carry.envs.obs, act_key)
        uniform = jax.random.uniform(act_key, explored.shape, minval=-1.0, maxval=1.0)
        action = jnp.where(i < warmup, uniform, explored)
        out = episodes.step(env, static.horizon, carry.envs, action * high, env_key)
        memory = replay.add(carry.memory, replay.Transitions(carry.envs.obs, action, out.reward, out.next_obs,
                                                            out.terminated.astype(jnp.float32)))
        learner, critic_loss, q = jax.lax.cond(
            i >= warmup, lambda lr: learn(lr, memory, hp, learn_key),
            lambda lr: (lr, jnp.float32(jnp.nan), jnp.float32(jnp.nan)), carry.learner)
        return Carry(learner, memory, out.envs), (out.ended_return, out.ended, critic_loss, q)

    def epoch(carry: Carry, hp, key: jax.Array, k):
        """``iterations`` iterations, then the evaluation; ``k`` is the epoch index."""
        steps_key, eval_key = loop.split_epoch_key(key)
        index = k * static.iterations + jnp.arange(static.iterations)
        carry, (return_sum, ended, critic_loss, q) = jax.lax.scan(
            lambda c, xs: iteration(c, hp, xs[1], xs[0]), carry,
            (index, jax.random.split(steps_key, static.iterations)))
        eval_return, eval_length = episodes.evaluate(
            env, lambda obs, key: act(carry.learner, obs, key), eval_key, static.eval_episodes, static.horizon)
        train_return, count = loop.ended_mean(return_sum, ended)
        metrics = {
            "env_steps": (k + 1) * static.steps_per_epoch,
            "train_return_mean": train_return,
            "train_episodes": count,
            "eval_return_mean": jnp.mean(eval_return),
            "eval_length_mean": jnp.mean(eval_length),
            "critic_loss": jnp.nanmean(critic_loss),
            "q_mean": jnp.nanmean(q),
        }
        return carry, metrics

    return loop.epoch_program(start, epoch, static, act)
