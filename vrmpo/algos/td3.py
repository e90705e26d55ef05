"""TD3 and DDPG, the off-policy baselines of Table 2 (paper D.5; Fujimoto et al. 2018, sfujim/TD3).

One update per env step, on a mini-batch of N from the replay memory:

- critics: y = r + gamma (1 - terminated) min_j Q_{bar omega_j}(s', a'), with
  a' = clip(mu_{bar phi}(s') + clip(eps, -c, c), -1, 1), eps ~ N(0, sigma_target^2)
  (target policy smoothing), and one Adam step on sum_j mean (Q_j(s, a) - y)^2;
- every ``policy_delay`` = d updates, one Adam step on the actor loss
  -mean Q_1(s, mu_phi(s)) (the deterministic policy gradient) and the soft
  update bar x <- tau x + (1 - tau) bar x of the actor and critic targets.

TD3 is this with two critics (clipped double Q), sigma_target = 0.2, c = 0.5,
d = 2. DDPG is sfujim's "OurDDPG": one critic, no smoothing, d = 1. Both use
the 400-300 ReLU nets with a tanh actor (``vrmpo.networks``), actions in
[-1, 1] scaled to the env's bounds, and explore with
clip(mu_phi(s) + N(0, exploration_noise^2), -1, 1). ``hp.lr`` is the Adam step of
actor and critics alike, as in sfujim/TD3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from vrmpo import networks, replay
from vrmpo.algos import loop, off_policy
from vrmpo.algos.pg import HParams


@dataclass(frozen=True)
class Settings(off_policy.Settings):
    """The algo.* keys of ``algo=td3`` and ``algo=ddpg``, besides the loop's."""

    critics: int  # 2: clipped double Q (TD3); 1: DDPG
    policy_noise: float  # sigma_target of target policy smoothing, in [-1, 1] units (0: none)
    noise_clip: float  # c
    policy_delay: int  # d
    tau: float
    exploration_noise: float


@dataclass(frozen=True)
class Static(Settings, loop.Schedule):
    """Everything fixed at compile time; counts are per run."""


class Learner(NamedTuple):
    actor: list
    critic: list  # [critics, ...] stacked
    actor_target: list
    critic_target: list
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    updates: jax.Array  # [] int32: updates so far (sfujim's total_it)


def _adam(lr) -> optax.GradientTransformation:
    """Adam with the (vmapped) step ``lr``; its state does not depend on lr, so init can use any."""
    return optax.chain(optax.scale_by_adam(), optax.scale(-lr))


def make_agent(static: Static, env) -> off_policy.Agent:
    """TD3 or DDPG as an ``off_policy.Agent``; its ``q_mean`` is min_j Q_j(s, a) on the critic's mini-batch."""
    obs_size, action_size = env.obs_size, env.action_size

    def init(key: jax.Array) -> Learner:
        actor_key, critic_key = jax.random.split(key)
        actor = networks.actor_init(actor_key, obs_size, action_size, static.hidden)
        critic = networks.critic_init(critic_key, obs_size, action_size, static.critics, static.hidden)
        return Learner(actor, critic, actor, critic, _adam(1.0).init(actor), _adam(1.0).init(critic),
                       jnp.zeros([], jnp.int32))

    def learn(learner: Learner, memory: replay.Replay, hp: HParams, key: jax.Array):
        adam = _adam(hp.lr)
        batch_key, noise_key = jax.random.split(key)
        batch = replay.sample(memory, batch_key, static.minibatch)
        noise = jnp.clip(static.policy_noise * jax.random.normal(noise_key, batch.action.shape),
                         -static.noise_clip, static.noise_clip)
        next_action = jnp.clip(networks.actor_apply(learner.actor_target, batch.next_obs) + noise, -1.0, 1.0)
        next_q = jnp.min(networks.critic_apply(learner.critic_target, batch.next_obs, next_action), axis=0)
        target = jax.lax.stop_gradient(batch.reward + hp.gamma * (1.0 - batch.terminated) * next_q)

        def critic_loss(critic):
            q = networks.critic_apply(critic, batch.obs, batch.action)  # [critics, N]
            return jnp.sum(jnp.mean((q - target) ** 2, axis=1)), jnp.mean(jnp.min(q, axis=0))

        (loss, q), grads = jax.value_and_grad(critic_loss, has_aux=True)(learner.critic)
        updates, critic_opt = adam.update(grads, learner.critic_opt, learner.critic)
        critic = optax.apply_updates(learner.critic, updates)
        count = learner.updates + 1

        def policy_step(args):
            """The delayed actor step against the new Q_1, then both soft updates."""
            actor, actor_opt, actor_target, critic_target = args
            grads = jax.grad(lambda a: -jnp.mean(networks.critic_apply(critic, batch.obs,
                                                                       networks.actor_apply(a, batch.obs))[0]))(actor)
            updates, actor_opt = adam.update(grads, actor_opt, actor)
            actor = optax.apply_updates(actor, updates)
            soft = lambda bar, x: jax.tree.map(lambda b, y: static.tau * y + (1.0 - static.tau) * b, bar, x)
            return actor, actor_opt, soft(actor_target, actor), soft(critic_target, critic)

        actor, actor_opt, actor_target, critic_target = jax.lax.cond(
            count % static.policy_delay == 0, policy_step, lambda args: args,
            (learner.actor, learner.actor_opt, learner.actor_target, learner.critic_target))
        return Learner(actor, critic, actor_target, critic_target, actor_opt, critic_opt, count), loss, q

    def explore(learner: Learner, obs: jax.Array, key: jax.Array) -> jax.Array:
        mean = networks.actor_apply(learner.actor, obs)
        return jnp.clip(mean + static.exploration_noise * jax.random.normal(key, mean.shape), -1.0, 1.0)

    return off_policy.Agent(init, explore, lambda learner, obs: networks.actor_apply(learner.actor, obs), learn)


def make_train(static: Static, env):
    """The ``loop.Program``; see ``off_policy.make_train``."""
    return off_policy.make_train(static, env, make_agent(static, env))
