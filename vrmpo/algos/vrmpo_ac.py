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
from vrmpo.algos import loop
from vrmpo.algos.pg import HParams
from vrmpo.rollout import select_rows

ACTOR_LOSSES = ("likelihood", "literal", "reparam")
ACTOR_ACTIONS = ("policy", "replay")
SOFT_UPDATES = ("target", "online")


@dataclass(frozen=True)
class Settings:
    """Algorithm 3's choices, as the algo.* config keys name them."""

    mirror: str
    step_size: str  # fixed | normalised (vrmpo.mirror.mirror_descent)
    num_envs: int  # envs stepped per iteration
    memory: int  # |D|
    minibatch: int  # N
    inner_steps: int  # m - 1
    start_steps: int  # env steps of uniform random actions before learning
    critic_lr: float
    kappa: float
    exploration_std: float
    actor_loss: str
    actor_actions: str
    soft_update: str
    eval_episodes: int


@dataclass(frozen=True)
class Static(Settings):
    """Everything fixed at compile time; counts are per run."""

    epochs: int
    iterations: int  # per epoch; each is one step of every env
    horizon: int  # episode length; longer episodes are truncated

    @property
    def start_iterations(self) -> int:
        return -(-self.start_steps // self.num_envs)

    @property
    def steps_per_epoch(self) -> int:
        return self.iterations * self.num_envs


class Nets(NamedTuple):
    actor: list
    critic: list  # stacked pair
    actor_target: list  # bar theta
    critic_target: list  # bar omega


class Carry(NamedTuple):
    nets: Nets
    critic_opt: optax.OptState
    memory: replay.Replay
    obs: jax.Array  # [E, obs_size]
    env_state: object  # [E, ...]
    episode_return: jax.Array  # [E]
    episode_length: jax.Array  # [E] int32


METRICS = ("train_return_mean", "train_episodes", "eval_return_mean", "eval_length_mean", "critic_loss",
           "q_mean")  # per epoch, in CSV order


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


class EnvStep(NamedTuple):
    transitions: replay.Transitions  # [E]
    obs: jax.Array  # [E, obs_size], reset where an episode ended
    env_state: object
    episode_return: jax.Array  # [E], 0 where an episode ended
    episode_length: jax.Array  # [E] int32
    ended_return: jax.Array  # [] sum of the returns of the episodes that ended
    ended: jax.Array  # [] how many ended


def step_envs(env, horizon: int, obs, env_state, episode_return, episode_length, action, key) -> EnvStep:
    """One step of E envs with ``action`` [E, action_size] in [-1, 1], then auto-reset.

    An episode ends when the env terminates or reaches ``horizon`` steps; only
    termination is stored as ``terminated``, and ``next_obs`` is the true s'
    before the reset.
    """
    e = obs.shape[0]
    env_key, reset_key = jax.random.split(key)
    next_obs, env_state, reward, terminated = jax.vmap(env.step)(
        jax.random.split(env_key, e), env_state, action * env.action_high)
    transitions = replay.Transitions(obs, action, reward, next_obs, terminated.astype(jnp.float32))
    episode_return = episode_return + reward
    episode_length = episode_length + 1
    done = terminated | (episode_length >= horizon)
    reset_obs, reset_state = jax.vmap(env.reset)(jax.random.split(reset_key, e))
    return EnvStep(transitions, select_rows(done, reset_obs, next_obs), select_rows(done, reset_state, env_state),
                   jnp.where(done, 0.0, episode_return), jnp.where(done, 0, episode_length),
                   jnp.sum(jnp.where(done, episode_return, 0.0)), jnp.sum(done))


def make_train(static: Static, env):
    """Returns ``(train, train_grid)`` for Algorithm 3 on a continuous-action ``env``.

    ``train(key, hparams) -> metrics``, each [K] (one entry per epoch):
    ``env_steps`` (cumulative), ``train_return_mean`` and ``train_episodes`` of
    the training episodes that ended in the epoch (NaN mean if none did),
    ``eval_return_mean`` and ``eval_length_mean`` of ``eval_episodes``
    deterministic episodes at the end of the epoch, ``critic_loss`` and
    ``q_mean`` (min_j Q on the actor's mini-batches) averaged over the epoch.
    ``train_grid(keys [G], hparams [G], progress=None)`` gives each [G, K],
    equals ``vmap(train)`` and reports progress after every epoch.
    """
    obs_size, action_size, high = env.obs_size, env.action_size, env.action_high
    sigma = static.exploration_std
    critic_opt = optax.adam(static.critic_lr)

    def start(key: jax.Array, hp: HParams):
        actor_key, critic_key, env_key, key = jax.random.split(key, 4)
        actor = networks.actor_init(actor_key, obs_size, action_size)
        critic = networks.critic_init(critic_key, obs_size, action_size)
        obs, env_state = jax.vmap(env.reset)(jax.random.split(env_key, static.num_envs))
        zeros = jnp.zeros(static.num_envs)
        carry = Carry(Nets(actor, critic, actor, critic), critic_opt.init(critic),
                      replay.init(static.memory, obs_size, action_size), obs, env_state,
                      zeros, zeros.astype(jnp.int32))
        return carry, jax.random.split(key, static.epochs)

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

    def learn(nets: Nets, opt_state, memory, hp: HParams, key):
        actor_key, critic_key = jax.random.split(key)
        actor, q = update_actor(nets, memory, hp, actor_key)
        critic, opt_state, critic_loss = update_critic(nets, opt_state, memory, hp, critic_key)
        soft = lambda bar, new: jax.tree.map(lambda b, x: static.kappa * b + (1.0 - static.kappa) * x, bar, new)
        actor_target, critic_target = soft(nets.actor_target, actor), soft(nets.critic_target, critic)
        if static.soft_update == "online":
            actor, critic = actor_target, critic_target
        return Nets(actor, critic, actor_target, critic_target), opt_state, critic_loss, q

    def iteration(carry: Carry, hp: HParams, key, i):
        """One domain step of every env, then (after the warm-up) one update. ``i``: iteration index."""
        act_key, env_key, learn_key = jax.random.split(key, 3)
        explored = explore(carry.nets.actor, carry.obs, act_key, sigma)
        uniform = jax.random.uniform(act_key, explored.shape, minval=-1.0, maxval=1.0)
        action = jnp.where(i < static.start_iterations, uniform, explored)
        out = step_envs(env, static.horizon, carry.obs, carry.env_state, carry.episode_return,
                        carry.episode_length, action, env_key)
        memory = replay.add(carry.memory, out.transitions)

        def update(args):
            nets, opt_state = args
            return learn(nets, opt_state, memory, hp, learn_key)

        def wait(args):
            nets, opt_state = args
            return nets, opt_state, jnp.float32(jnp.nan), jnp.float32(jnp.nan)

        nets, opt_state, critic_loss, q = jax.lax.cond(
            i >= static.start_iterations, update, wait, (carry.nets, carry.critic_opt))
        carry = Carry(nets, opt_state, memory, out.obs, out.env_state, out.episode_return, out.episode_length)
        return carry, (out.ended_return, out.ended, critic_loss, q)

    def evaluate(actor, key):
        """``eval_episodes`` fresh episodes with the deterministic action tanh f(s): mean return, length."""
        n = static.eval_episodes
        obs, state = jax.vmap(env.reset)(jax.random.split(key, n))

        def running(c):
            return (c[0] < static.horizon) & jnp.any(c[3])

        def body(c):
            t, obs, state, alive, ret, length = c
            next_obs, state_new, reward, terminated = jax.vmap(env.step)(
                jax.random.split(jax.random.fold_in(key, t), n), state, networks.actor_apply(actor, obs) * high)
            return (t + 1, select_rows(alive, next_obs, obs), select_rows(alive, state_new, state), alive & ~terminated,
                    ret + reward * alive, length + alive)

        zeros = jnp.zeros(n)
        c = jax.lax.while_loop(running, body, (jnp.zeros([], jnp.int32), obs, state, jnp.ones(n, bool),
                                               zeros, zeros))
        return jnp.mean(c[4]), jnp.mean(c[5])

    def epoch(carry: Carry, hp: HParams, key: jax.Array, k):
        """``iterations`` iterations, then the evaluation; ``k`` is the epoch index."""
        steps_key, eval_key = jax.random.split(key)
        index = k * static.iterations + jnp.arange(static.iterations)
        carry, (return_sum, ended, critic_loss, q) = jax.lax.scan(
            lambda c, xs: iteration(c, hp, xs[1], xs[0]), carry,
            (index, jax.random.split(steps_key, static.iterations)))
        eval_return, eval_length = evaluate(carry.nets.actor, eval_key)
        episodes = jnp.sum(ended)
        metrics = {
            "env_steps": (k + 1) * static.steps_per_epoch,
            "train_return_mean": jnp.where(episodes > 0, jnp.sum(return_sum) / jnp.maximum(episodes, 1), jnp.nan),
            "train_episodes": episodes,
            "eval_return_mean": eval_return,
            "eval_length_mean": eval_length,
            "critic_loss": jnp.nanmean(critic_loss),
            "q_mean": jnp.nanmean(q),
        }
        return carry, metrics

    def summarise(metrics):
        return jnp.int32(static.steps_per_epoch), metrics["eval_return_mean"]

    def train(key: jax.Array, hp: HParams) -> dict[str, jax.Array]:
        return loop.train_one(start, epoch, static.epochs, key, hp)

    def train_grid(keys: jax.Array, hp: HParams, progress: Callable | None = None):
        return loop.train_grid(start, epoch, summarise, static.epochs, keys, hp, progress, every=1)

    return train, train_grid
