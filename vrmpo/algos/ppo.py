"""PPO's policy step: the clipped surrogate objective (Schulman et al. 2017; OpenAI baselines' ppo2).

On the update's batch of B = T * E samples, ``epochs`` passes over
``minibatches`` random minibatches, each one Adam step (lr ``hp.lr``, eps 1e-5,
gradients clipped to global norm ``max_grad_norm``) on

    -mean min(r A, clip(r, 1 - clip, 1 + clip) A) - entropy_coef * mean H(pi(.|s)),

with r = pi_theta(a|s) / pi_old(a|s) and A the GAE advantages standardised
over the minibatch. The value net is fitted apart (``vrmpo.algos.on_policy``).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from vrmpo.algos.on_policy import Batch, Head, Policy, Update, minibatches


@dataclass(frozen=True)
class Settings:
    """The algo.update.* keys of ``algo=ppo``."""

    clip: float
    epochs: int
    minibatches: int
    entropy_coef: float
    max_grad_norm: float

    def build(self, head: Head) -> Update:
        def optimizer(lr):
            return optax.chain(optax.clip_by_global_norm(self.max_grad_norm), optax.scale_by_adam(eps=1e-5),
                               optax.scale(-lr))

        def loss(policy: Policy, batch: Batch) -> jax.Array:
            out = head.out(policy, batch.obs)
            ratio = jnp.exp(head.log_prob(policy, out, batch.action) - batch.log_prob)
            adv = (batch.advantage - jnp.mean(batch.advantage)) / (jnp.std(batch.advantage) + 1e-8)
            clipped = jnp.clip(ratio, 1.0 - self.clip, 1.0 + self.clip)
            return (-jnp.mean(jnp.minimum(ratio * adv, clipped * adv))
                    - self.entropy_coef * jnp.mean(head.entropy(policy, out)))

        def step(policy: Policy, opt_state, batch: Batch, hp, key: jax.Array):
            opt = optimizer(hp.lr)
            size = batch.log_prob.shape[0]

            def minibatch_step(carry, index):
                policy, opt_state = carry
                grads = jax.grad(loss)(policy, jax.tree.map(lambda x: x[index], batch))
                updates, opt_state = opt.update(grads, opt_state, policy)
                return (optax.apply_updates(policy, updates), opt_state), None

            index = jax.vmap(lambda k: minibatches(k, size, self.minibatches))(
                jax.random.split(key, self.epochs)).reshape(-1, size // self.minibatches)
            (policy, opt_state), _ = jax.lax.scan(minibatch_step, (policy, opt_state), index)
            return policy, opt_state

        return Update(lambda policy: optimizer(1.0).init(policy), step)  # the state does not depend on lr
