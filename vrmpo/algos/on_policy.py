"""The on-policy loop of PPO and TRPO, the policy-search baselines of Table 2 (paper D.5).

Update k (one "iteration"):

1. a rollout of ``rollout_steps`` = T steps in each of ``num_envs`` = E envs
   with pi_theta (auto-reset; time-limit truncation bootstraps);
2. GAE(gamma, lambda) advantages A_t from the value net (Schulman et al. 2016):
   delta_t = r_t + gamma (1 - terminated_t) V(s'_t) - V(s_t),
   A_t = delta_t + gamma lambda (1 - done_t) A_{t+1}, returns A_t + V(s_t);
3. the policy step of ``algo.update`` (``ppo``: the clipped objective;
   ``trpo``: the natural gradient under a KL bound), on the [T * E] batch;
4. ``value_epochs`` passes of ``value_minibatches`` Adam steps on
   mean (V(s) - return)^2, as Spinning Up fits V apart from the policy.

Policies are D.5's shared architecture (``hidden``, ReLU) with a linear
output: Gaussian N(mu(s), exp(log_std)^2) with a state-independent log_std
for continuous actions (clipped to [-1, 1] and scaled to the bounds only in
the env; log-probs are of the unclipped sample), softmax for discrete ones.
With ``normalize_observations`` the nets see (s - mean) / std clipped to
[-10, 10] (baselines' VecNormalize), with running statistics held fixed during
an update and merged with its batch afterwards, so the update's ratios start at 1.
An epoch is ``iterations`` updates, then ``eval_episodes`` episodes with the
mean action (argmax for discrete actions).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from vrmpo import episodes, networks
from vrmpo.algos import loop
from vrmpo.algos.pg import HParams

METRICS = ("train_return_mean", "train_episodes", "eval_return_mean", "eval_length_mean", "critic_loss",
           "kl")  # per epoch, in CSV order


@dataclass(frozen=True)
class Settings:
    """The algo.* keys shared by PPO and TRPO; ``update`` holds the method's own (algo.update.*)."""

    update: Any  # ppo.Settings | trpo.Settings: ``update.build(head) -> Update``
    num_envs: int  # E
    rollout_steps: int  # T
    hidden: tuple[int, ...]
    gae_lambda: float
    value_lr: float
    value_epochs: int
    value_minibatches: int
    normalize_observations: bool
    init_log_std: float
    eval_episodes: int

    @property
    def steps_per_iteration(self) -> int:
        return self.num_envs * self.rollout_steps


@dataclass(frozen=True)
class Static(Settings, loop.Schedule):
    """Everything fixed at compile time; counts are per run."""


class Policy(NamedTuple):
    net: list  # mlp params: obs -> mu [A] or logits [num_actions]
    log_std: jax.Array | None  # [A] for continuous actions


class Batch(NamedTuple):
    """One update's [B] = [T * E] samples, flattened."""

    obs: jax.Array  # [B, obs_size], normalised
    action: jax.Array  # [B, A] float or [B] int32
    log_prob: jax.Array  # [B] under the rollout's policy
    advantage: jax.Array  # [B]
    returns: jax.Array  # [B]


class Head(NamedTuple):
    """The policy's distribution, continuous (Gaussian) or discrete (softmax): pure functions of a Policy."""

    continuous: bool

    def out(self, policy: Policy, obs: jax.Array) -> jax.Array:
        return networks.mlp_apply(policy.net, obs)

    def log_prob(self, policy: Policy, out: jax.Array, action: jax.Array) -> jax.Array:
        if self.continuous:
            z = (action - out) * jnp.exp(-policy.log_std)
            return -0.5 * jnp.sum(z**2 + 2 * policy.log_std + math.log(2 * math.pi), axis=-1)
        return jnp.take_along_axis(jax.nn.log_softmax(out), action[..., None], -1)[..., 0]

    def entropy(self, policy: Policy, out: jax.Array) -> jax.Array:
        if self.continuous:
            return jnp.broadcast_to(jnp.sum(policy.log_std + 0.5 * math.log(2 * math.pi * math.e)), out.shape[:-1])
        return -jnp.sum(jax.nn.softmax(out) * jax.nn.log_softmax(out), axis=-1)

    def kl(self, old: Policy, old_out: jax.Array, new: Policy, new_out: jax.Array) -> jax.Array:
        """KL(pi_old || pi_new) per sample: [B]."""
        if self.continuous:
            var_old, var_new = jnp.exp(2 * old.log_std), jnp.exp(2 * new.log_std)
            return jnp.sum(new.log_std - old.log_std + (var_old + (old_out - new_out) ** 2) / (2 * var_new) - 0.5,
                           axis=-1)
        logp_old, logp_new = jax.nn.log_softmax(old_out), jax.nn.log_softmax(new_out)
        return jnp.sum(jnp.exp(logp_old) * (logp_old - logp_new), axis=-1)

    def sample(self, policy: Policy, out: jax.Array, key: jax.Array) -> jax.Array:
        if self.continuous:
            return out + jnp.exp(policy.log_std) * jax.random.normal(key, out.shape)
        return jax.random.categorical(key, out).astype(jnp.int32)

    def mode(self, out: jax.Array) -> jax.Array:
        return out if self.continuous else jnp.argmax(out, -1).astype(jnp.int32)


class Normaliser(NamedTuple):
    """Running mean and variance of observations (Chan et al.'s parallel merge)."""

    mean: jax.Array  # [obs_size]
    var: jax.Array  # [obs_size]
    count: jax.Array  # []

    def apply(self, obs: jax.Array, on: bool) -> jax.Array:
        return jnp.clip((obs - self.mean) / jnp.sqrt(self.var + 1e-8), -10.0, 10.0) if on else obs

    def merge(self, obs: jax.Array) -> Normaliser:
        """The statistics of everything seen plus ``obs`` [B, obs_size]."""
        n = obs.shape[0]
        mean, var = jnp.mean(obs, 0), jnp.var(obs, 0)
        total = self.count + n
        delta = mean - self.mean
        new_mean = self.mean + delta * n / total
        m2 = self.var * self.count + var * n + delta**2 * self.count * n / total
        return Normaliser(new_mean, m2 / total, total)


class Learner(NamedTuple):
    policy: Policy
    value: list
    policy_opt: Any  # the method's own state (Adam for PPO; nothing for TRPO)
    value_opt: optax.OptState
    normaliser: Normaliser


class Carry(NamedTuple):
    learner: Learner
    envs: episodes.Envs


class Update(NamedTuple):
    """A policy step: ``init(policy) -> state``, ``step(policy, state, batch, hp, key) -> (policy, state)``."""

    init: Callable
    step: Callable


def minibatches(key: jax.Array, size: int, count: int) -> jax.Array:
    """A random partition of range(size) into ``count`` equal minibatches: [count, size // count]."""
    return jax.random.permutation(key, size).reshape(count, size // count)


def gae(reward, terminated, done, value, next_value, gamma, lam):
    """Advantages and returns, each [T, E], from [T, E] inputs (see the module docstring)."""
    delta = reward + gamma * (1.0 - terminated) * next_value - value

    def back(carry, xs):
        delta_t, done_t = xs
        carry = delta_t + gamma * lam * (1.0 - done_t) * carry
        return carry, carry

    _, advantage = jax.lax.scan(back, jnp.zeros_like(delta[0]), (delta, done), reverse=True)
    return advantage, advantage + value


def make_train(static: Static, env):
    """The ``loop.Program``: ``program.train(key, hparams) -> metrics``, each [K] (one per epoch).

    Metrics: ``env_steps`` (cumulative), ``train_return_mean`` and
    ``train_episodes`` of the training episodes that ended in the epoch,
    ``eval_return_mean`` and ``eval_length_mean`` of the evaluation,
    ``critic_loss`` (the value loss before each update's fit) and ``kl``
    (mean KL(pi_old || pi_new) of each update), averaged over the epoch.
    """
    continuous = hasattr(env, "action_size")
    head = Head(continuous)
    update = static.update.build(head)
    obs_size = env.obs_size
    out_size = env.action_size if continuous else env.num_actions
    high = env.action_high if continuous else None
    norm = static.normalize_observations
    value_opt = optax.adam(static.value_lr)
    batch_size = static.steps_per_iteration  # T * E; config.py checks the minibatch counts divide it

    def env_action(action):
        return jnp.clip(action, -1.0, 1.0) * high if continuous else action

    def init(key: jax.Array) -> Learner:
        policy_key, value_key = jax.random.split(key)
        net = networks.mlp_init(policy_key, [obs_size, *static.hidden, out_size])
        w, b = net[-1]
        net[-1] = (0.01 * w, 0.0 * b)  # a near-uniform (or zero-mean) first policy, as baselines' 0.01 gain
        log_std = jnp.full(out_size, static.init_log_std) if continuous else None
        policy = Policy(net, log_std)
        value = networks.mlp_init(value_key, [obs_size, *static.hidden, 1])
        zeros = jnp.zeros(obs_size)
        return Learner(policy, value, update.init(policy), value_opt.init(value),
                       Normaliser(zeros, zeros + 1.0, jnp.float32(1e-4)))

    def start(key: jax.Array, hp: HParams):
        learner_key, env_key, key = jax.random.split(key, 3)
        return (Carry(init(learner_key), episodes.reset(env, env_key, static.num_envs)),
                jax.random.split(key, static.epochs))

    def v(value, obs):
        return networks.mlp_apply(value, obs)[..., 0]

    def fit_value(value, opt_state, obs, returns, key):
        def step(carry, index):
            value, opt_state = carry
            loss, grads = jax.value_and_grad(lambda w: jnp.mean((v(w, obs[index]) - returns[index]) ** 2))(value)
            updates, opt_state = value_opt.update(grads, opt_state, value)
            return (optax.apply_updates(value, updates), opt_state), loss

        index = jax.vmap(lambda k: minibatches(k, batch_size, static.value_minibatches))(
            jax.random.split(key, static.value_epochs)).reshape(-1, batch_size // static.value_minibatches)
        (value, opt_state), losses = jax.lax.scan(step, (value, opt_state), index)
        return value, opt_state, losses[0]

    def iteration(carry: Carry, hp: HParams, key):
        rollout_key, update_key, value_key = jax.random.split(key, 3)
        learner = carry.learner

        def env_step(envs, key):
            act_key, env_key = jax.random.split(key)
            obs = learner.normaliser.apply(envs.obs, norm)
            out = head.out(learner.policy, obs)
            action = head.sample(learner.policy, out, act_key)
            step = episodes.step(env, static.horizon, envs, env_action(action), env_key)
            sample = (envs.obs, action, head.log_prob(learner.policy, out, action), step.reward, step.next_obs,
                      step.terminated.astype(jnp.float32), step.done.astype(jnp.float32))
            return step.envs, (sample, step.ended_return, step.ended)

        envs, (samples, ended_return, ended) = jax.lax.scan(
            env_step, carry.envs, jax.random.split(rollout_key, static.rollout_steps))
        raw_obs, action, log_prob, reward, next_obs, terminated, done = samples  # each [T, E, ...]
        obs = learner.normaliser.apply(raw_obs, norm)
        advantage, returns = gae(reward, terminated, done, v(learner.value, obs),
                                 v(learner.value, learner.normaliser.apply(next_obs, norm)), hp.gamma,
                                 static.gae_lambda)
        flat = lambda x: x.reshape(batch_size, *x.shape[2:])
        batch = Batch(flat(obs), flat(action), flat(log_prob), flat(advantage), flat(returns))
        policy, policy_opt = update.step(learner.policy, learner.policy_opt, batch, hp, update_key)
        kl = jnp.mean(head.kl(learner.policy, head.out(learner.policy, batch.obs), policy,
                              head.out(policy, batch.obs)))
        value, value_opt_state, value_loss = fit_value(learner.value, learner.value_opt, batch.obs, batch.returns,
                                                       value_key)
        normaliser = learner.normaliser.merge(flat(raw_obs)) if norm else learner.normaliser
        learner = Learner(policy, value, policy_opt, value_opt_state, normaliser)
        return Carry(learner, envs), (jnp.sum(ended_return), jnp.sum(ended), value_loss, kl)

    def act(learner: Learner, obs, key):
        """The evaluation's action: the mean (argmax for discrete actions) of the policy on normalised obs."""
        del key
        return env_action(head.mode(head.out(learner.policy, learner.normaliser.apply(obs, norm))))

    def epoch(carry: Carry, hp: HParams, key: jax.Array, k):
        steps_key, eval_key = loop.split_epoch_key(key)
        carry, (return_sum, ended, value_loss, kl) = jax.lax.scan(
            lambda c, key: iteration(c, hp, key), carry, jax.random.split(steps_key, static.iterations))
        eval_return, eval_length = episodes.evaluate(env, lambda obs, key: act(carry.learner, obs, key), eval_key,
                                                     static.eval_episodes, static.horizon)
        train_return, count = loop.ended_mean(return_sum, ended)
        metrics = {
            "env_steps": (k + 1) * static.steps_per_epoch,
            "train_return_mean": train_return,
            "train_episodes": count,
            "eval_return_mean": jnp.mean(eval_return),
            "eval_length_mean": jnp.mean(eval_length),
            "critic_loss": jnp.mean(value_loss),
            "kl": jnp.mean(kl),
        }
        return carry, metrics

    return loop.epoch_program(start, epoch, static, act)
