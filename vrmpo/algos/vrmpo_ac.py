"""On-line VRMPO, the practical off-policy actor-critic form of variance-reduced mirror policy
optimization (MPO) used for MuJoCo (paper Appendix D.2, Algorithm 3).

Iteration k is one domain step of ``num_envs`` envs, then:

1. a ~ pi_theta(.|s) in every env; (s, a, r, s', terminated) goes into the replay memory D.
2. Actor, m mirror steps against the critics of iteration k-1: G_{k,0} is the
   loss gradient on a mini-batch of N; for t = 1..m-1 a fresh mini-batch gives
   delta_{k,t} = grad L(theta_{k,t}) - grad L(theta_{k,t-1}) on that same batch
   (eq. 69/71) and G_{k,t} = delta_{k,t} + G_{k,t-1} (eq. 72), each followed by
   the l_p mirror step (eq. 73). This is ``estimators.recursive`` chained with
   ``mirror.mirror_descent``, the very transformation Algorithm 2 uses.
3. Critics, m-1 Adam steps on fresh mini-batches (eq. 74/75), both toward the
   min over the pair (double Q, eq. 70).
4. The soft update with kappa of actor and critics.

Where the box is ambiguous, these are the choices (config keys in brackets):

- Policy: pi_theta(a|s) = N(tanh f_theta(s), sigma^2 I) in [-1, 1]^A, clipped
  there and scaled to the env's bounds; f is D.5's 400-300 ReLU actor and
  sigma is fixed [exploration_std]. The loss needs log pi, and a fixed sigma
  keeps exploring without an entropy bonus. Evaluation acts with tanh f_theta(s).
- Actions in the actor loss [actor_actions]: ``policy`` (default) samples a_i
  ~ pi_{theta_{k,t}}(.|s_i) at the replay states and keeps that a_i for the
  theta_{k,t-1} term too, as eq. 69 takes both gradients at the same (s_i, a_i).
  ``replay`` uses the stored actions, as the box reads; they come from older
  policies, so grad log pi * Q is then not the gradient of E_{a~pi} Q.
- Actor loss [actor_loss]: ``likelihood`` (default) is the paper's loss with a
  baseline, L = -log pi_theta(a|s) * A(s, a), A = min_j Q_j(s, a) - min_j Q_j(s, tanh f(s))
  divided by its standard deviation over the mini-batch. The baseline leaves
  the expectation unchanged and the scaling makes one lr serve every reward
  scale; both are fixed per mini-batch, so delta_{k,t} still compares one
  function at two thetas. ``reparam`` is L = -min_j Q_j(s, tanh f_theta(s) + sigma eps)
  with eps shared by both terms, the pathwise gradient of the same objective.
  ``literal`` is -log pi_theta(a|s) * min_j Q_j(s, a) with neither baseline nor
  scaling, the box word for word.
- Critic target: eq. 74 regresses Q_omega on the previous critic, which alone
  never sees a reward, so the target is the TD one,
  y = r + gamma (1 - terminated) min_j Q_{bar omega_j}(s', a'), a' ~ pi_{bar theta}(.|s'),
  with bar the soft-updated params. Time-limit truncation bootstraps.
- Soft update [soft_update]: ``target`` (default) keeps soft-updated copies
  bar theta <- kappa bar theta + (1 - kappa) theta (and bar omega) as target
  networks, TD3's tau = 1 - kappa, while the online params carry on.
  ``online`` is the box literally: the online params become the average.
  With kappa near 1 that slows learning by a factor 1 - kappa.
- Warm-up [start_steps]: that many env steps of uniform random actions before
  the first update, as sfujim/TD3's start_timesteps.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from vrmpo import estimators, networks, replay
from vrmpo import mirror as mirror_lib
from vrmpo.algos import loop, off_policy
from vrmpo.algos.pg import HParams

ACTOR_LOSSES = ("likelihood", "literal", "reparam")
ACTOR_ACTIONS = ("policy", "replay")
SOFT_UPDATES = ("target", "online")


@dataclass(frozen=True)
class Settings(off_policy.Settings):
    """Algorithm 3's choices, as the algo.* config keys name them, besides the loop's."""

    mirror: str
    step_size: str  # fixed | normalised (vrmpo.mirror.mirror_descent)
    inner_steps: int  # m - 1
    critic_lr: float
    kappa: float
    exploration_std: float
    actor_loss: str
    actor_actions: str
    soft_update: str


@dataclass(frozen=True)
class Static(Settings, loop.Schedule):
    """Everything fixed at compile time; counts are per run."""


class Nets(NamedTuple):
    actor: list
    critic: list  # stacked pair
    actor_target: list  # bar theta
    critic_target: list  # bar omega


class Learner(NamedTuple):
    nets: Nets
    critic_opt: optax.OptState


def _actor_optimizer(static: Static, hp: HParams) -> optax.GradientTransformationExtraArgs:
    """The recursive estimator chained with the mirror step (eq. 72/73)."""
    return optax.chain(estimators.recursive(),
                       mirror_lib.mirror_descent(hp.lr, mirror_lib.make(static.mirror, hp.p), static.step_size))


def explore(actor, obs: jax.Array, key: jax.Array, sigma: float) -> jax.Array:
    """a ~ N(tanh f(s), sigma^2 I) clipped to [-1, 1]: obs [..., obs_size] -> [..., action_size]."""
    mean = networks.actor_apply(actor, obs)
    return jnp.clip(mean + sigma * jax.random.normal(key, mean.shape), -1.0, 1.0)


def min_q(critic, obs: jax.Array, action: jax.Array) -> jax.Array:
    """min_j Q_j(s, a) over the critic pair (double Q): [...]."""
    return jnp.min(networks.critic_apply(critic, obs, action), axis=0)


def actor_grad_fn(static: Static, batch: replay.Transitions, critic, theta_now, key: jax.Array):
    """Returns (grad_fn, q): grad_fn(theta) is the actor-loss gradient on ``batch`` (eq. 69/71).

    The actions (or reparameterisation noise), the critic and the advantage
    scale are drawn or computed once, at ``theta_now``, so grad_fn(theta_{k,t})
    and grad_fn(theta_{k,t-1}) differentiate one function. q is the mean
    min_j Q over the batch's actions, for the logs.
    """
    sigma = static.exploration_std
    noise = jax.random.normal(key, batch.action.shape)
    if static.actor_loss == "reparam":
        def loss(theta):
            return -jnp.mean(min_q(critic, batch.obs, networks.actor_apply(theta, batch.obs) + sigma * noise))

        return jax.grad(loss), jnp.mean(min_q(critic, batch.obs, networks.actor_apply(theta_now, batch.obs)))
    mean_now = networks.actor_apply(theta_now, batch.obs)
    action = jnp.clip(mean_now + sigma * noise, -1.0, 1.0) if static.actor_actions == "policy" else batch.action
    q = min_q(critic, batch.obs, action)
    advantage = q
    if static.actor_loss == "likelihood":
        advantage = q - min_q(critic, batch.obs, mean_now)
        advantage = advantage / (jnp.std(advantage) + 1e-6)

    def loss(theta):  # -log N(a; tanh f_theta(s), sigma^2 I) * A, up to a constant
        log_prob = -0.5 * jnp.sum((action - networks.actor_apply(theta, batch.obs)) ** 2, -1) / sigma**2
        return -jnp.mean(log_prob * advantage)

    return jax.grad(loss), jnp.mean(q)


def actor_steps(opt: optax.GradientTransformationExtraArgs, theta, grad_fn_at: Callable, keys: jax.Array):
    """theta_{k,0} -> theta_{k,m}: G_{k,0} on the first batch, then m - 1 recursive steps (eq. 69-73).

    ``grad_fn_at(theta_now, key) -> (grad_fn, q)`` draws step t's mini-batch;
    ``keys`` is [m]. Returns theta_{k,m}, the estimates G_{k,0..m-1} (each like
    theta, stacked [m]) and q [m].
    """
    state = opt.init(theta)

    def step(theta, state, key, refresh: bool):
        grad_fn, q = grad_fn_at(theta, key)
        updates, state = opt.update(grad_fn(theta), state, theta, grad_fn=grad_fn, refresh=refresh)
        return optax.apply_updates(theta, updates), state, state[0].estimate, q

    theta, state, first, q = step(theta, state, keys[0], True)

    def inner(carry, key):
        theta, state = carry
        theta, state, estimate, q = step(theta, state, key, False)
        return (theta, state), (estimate, q)

    (theta, _), (rest, qs) = jax.lax.scan(inner, (theta, state), keys[1:])
    stack = lambda a, b: jnp.concatenate([a[None], b])
    return theta, jax.tree.map(stack, first, rest), stack(q, qs)


def make_train(static: Static, env):
    """The ``loop.Program`` of Algorithm 3 on a continuous-action ``env``; see ``off_policy.make_train``."""
    obs_size, action_size = env.obs_size, env.action_size
    sigma = static.exploration_std
    critic_opt = optax.adam(static.critic_lr)

    def init(key: jax.Array) -> Learner:
        actor_key, critic_key = jax.random.split(key)
        actor = networks.actor_init(actor_key, obs_size, action_size, static.hidden)
        critic = networks.critic_init(critic_key, obs_size, action_size, hidden=static.hidden)
        return Learner(Nets(actor, critic, actor, critic), critic_opt.init(critic))

    def update_actor(nets: Nets, memory, hp: HParams, key):
        def grad_fn_at(theta, key):
            batch_key, noise_key = jax.random.split(key)
            return actor_grad_fn(static, replay.sample(memory, batch_key, static.minibatch), nets.critic, theta,
                                 noise_key)

        keys = jax.random.split(key, 1 + static.inner_steps)
        theta, _, q = actor_steps(_actor_optimizer(static, hp), nets.actor, grad_fn_at, keys)
        return theta, jnp.mean(q)

    def update_critic(nets: Nets, opt_state, memory, hp: HParams, key):
        """m - 1 Adam steps toward the double-Q TD target of the soft-updated nets (eq. 70/74/75)."""

        def step(carry, key):
            critic, opt_state = carry
            batch_key, action_key = jax.random.split(key)
            batch = replay.sample(memory, batch_key, static.minibatch)
            next_action = explore(nets.actor_target, batch.next_obs, action_key, sigma)
            target = batch.reward + hp.gamma * (1.0 - batch.terminated) * min_q(
                nets.critic_target, batch.next_obs, next_action)

            def loss(critic):
                q = networks.critic_apply(critic, batch.obs, batch.action)  # [2, N]
                return jnp.sum(jnp.mean((q - jax.lax.stop_gradient(target)) ** 2, axis=1))

            value, grads = jax.value_and_grad(loss)(critic)
            updates, opt_state = critic_opt.update(grads, opt_state, critic)
            return (optax.apply_updates(critic, updates), opt_state), value

        (critic, opt_state), losses = jax.lax.scan(step, (nets.critic, opt_state),
                                                   jax.random.split(key, static.inner_steps))
        return critic, opt_state, jnp.mean(losses)

    def learn(learner: Learner, memory, hp: HParams, key):
        nets = learner.nets
        actor_key, critic_key = jax.random.split(key)
        actor, q = update_actor(nets, memory, hp, actor_key)
        critic, opt_state, critic_loss = update_critic(nets, learner.critic_opt, memory, hp, critic_key)
        soft = lambda bar, new: jax.tree.map(lambda b, x: static.kappa * b + (1.0 - static.kappa) * x, bar, new)
        actor_target, critic_target = soft(nets.actor_target, actor), soft(nets.critic_target, critic)
        if static.soft_update == "online":
            actor, critic = actor_target, critic_target
        return Learner(Nets(actor, critic, actor_target, critic_target), opt_state), critic_loss, q

    agent = off_policy.Agent(
        init=init,
        explore=lambda learner, obs, key: explore(learner.nets.actor, obs, key, sigma),
        act=lambda learner, obs: networks.actor_apply(learner.nets.actor, obs),
        learn=learn,
    )
    return off_policy.make_train(static, env, agent)
