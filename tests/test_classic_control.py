"""gymnax classic control against gymnasium, transition by transition from the same states."""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnax.environments.classic_control import acrobot, cartpole, mountain_car

from vrmpo import envs, policies
from vrmpo.rollout import policy_gradient, rollout, step_weights, surrogate_loss


# name -> (gymnasium id, gymnax state from gymnasium's state vector)
def state_of(cls, *fields):
    return lambda s: cls(time=0, **{f: jnp.float32(v) for f, v in zip(fields, s, strict=True)})


CASES = {
    "cartpole": ("CartPole-v1", state_of(cartpole.EnvState, "x", "x_dot", "theta", "theta_dot")),
    "acrobot": ("Acrobot-v1", state_of(acrobot.EnvState, "joint_angle1", "joint_angle2", "velocity_1",
                                       "velocity_2")),
    "mountain_car": ("MountainCar-v0", state_of(mountain_car.EnvState, "position", "velocity")),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_transitions_match_gymnasium(name):
    gym_id, to_state = CASES[name]
    ours = envs.make(name)
    reference = gym.make(gym_id).unwrapped
    step = jax.jit(ours.step)
    rng = np.random.default_rng(0)
    reference.reset(seed=0)
    terminations = 0
    for t in range(300):
        state = to_state(np.array(reference.state, np.float64))
        action = int(rng.integers(ours.num_actions))
        obs, _, reward, terminated = step(jax.random.key(t), state, jnp.int32(action))
        ref_obs, ref_reward, ref_terminated, _, _ = reference.step(action)
        np.testing.assert_allclose(obs, ref_obs, atol=1e-4, rtol=1e-4)
        assert float(reward) == pytest.approx(ref_reward, abs=1e-4)
        assert bool(terminated) == ref_terminated
        if ref_terminated:
            terminations += 1
            reference.reset(seed=t)
    if name == "cartpole":
        assert terminations > 5  # the comparison crossed many terminations


def test_spaces_match_gymnasium():
    for name, (gym_id, _) in CASES.items():
        ours, reference = envs.make(name), gym.make(gym_id)
        assert ours.num_actions == reference.action_space.n
        assert ours.obs_shape == reference.observation_space.shape


def test_returns_and_lengths_across_terminations_and_the_time_limit():
    env = envs.make("cartpole")
    policy = policies.mlp(env)
    traj = rollout(jax.random.key(0), env, policy, policy.init(jax.random.key(1)), 32, 500)
    lengths = np.asarray(traj.mask.sum(1))
    np.testing.assert_array_equal(np.asarray(traj.rewards.sum(1)), lengths)  # +1 per real step
    assert 8 < lengths.mean() < 60  # a near-uniform random policy lasts ~22 steps
    np.testing.assert_array_equal(np.asarray(traj.truncated), lengths == 500)
    # MountainCar: a random policy never reaches the flag, so every episode is cut at Gym's 200 steps.
    env = envs.make("mountain_car")
    policy = policies.mlp(env)
    traj = rollout(jax.random.key(0), env, policy, policy.init(jax.random.key(1)), 8, 200)
    assert bool(traj.truncated.all())
    np.testing.assert_array_equal(np.asarray(traj.rewards.sum(1)), -200.0)


def test_mlp_shapes_and_near_uniform_start():
    env = envs.make("acrobot")
    policy = policies.mlp(env, hidden=(200, 100))
    params = policy.init(jax.random.key(0))
    assert [w.shape for w, _ in params] == [(6, 200), (200, 100), (100, 3)]
    probs = jax.nn.softmax(policy.logits(params, jnp.ones(6)))
    assert float(jnp.max(jnp.abs(probs - 1 / 3))) < 0.05


@pytest.mark.parametrize("chunk", [7, 64, 500])
def test_chunked_policy_gradient_equals_the_full_gradient(chunk):
    """Skipping the chunks after the longest episode loses nothing, whatever the chunk size."""
    env = envs.make("cartpole")
    policy = policies.mlp(env, hidden=(16, 8), final_scale=1.0)
    params = policy.init(jax.random.key(3))
    traj = rollout(jax.random.key(4), env, policy, params, 6, 500)
    assert float(traj.mask.sum(1).max()) < 500  # the loop stopped early
    weights = step_weights(traj, 0.99, "reward_to_go")
    full = jax.grad(surrogate_loss)(params, policy, traj, weights)
    chunked = policy_gradient(params, policy, traj, weights, chunk=chunk)
    for a, b in zip(jax.tree.leaves(full), jax.tree.leaves(chunked)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)
