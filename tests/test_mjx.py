"""The MuJoCo tasks from brax: the backend the config names, sizes, action bounds, termination."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vrmpo import envs

# (obs_size, action_size) of the Gym v2 tasks the paper uses (Section 6.2)
SIZES = {"hopper": (11, 3), "walker2d": (17, 6), "halfcheetah": (17, 6), "reacher": (11, 2),
         "inverted_pendulum": (4, 1), "inverted_double_pendulum": (8, 1)}


make = functools.cache(envs.make)  # brax builds each MJX model anew (~1 s)
pytestmark = pytest.mark.xdist_group("mjx")  # one pytest-xdist worker, so the cache is built once


@pytest.mark.parametrize("name", envs.MUJOCO)
def test_each_task_is_brax_on_the_named_backend_with_gyms_sizes_and_unit_action_bounds(name):
    env = make(name)
    assert type(env._env).__module__.startswith("brax.envs.")
    assert env._env.backend == "mjx"
    assert (env.obs_size, env.action_size) == SIZES[name]
    ctrl = np.asarray(env._env.sys.actuator_ctrlrange)
    if name == "inverted_pendulum":  # brax's class maps [-1, 1] onto its [-3, 3] itself
        assert ctrl.tolist() == [[-3.0, 3.0]]
    else:
        assert (ctrl == [-1.0, 1.0]).all()
    assert env.action_high == 1.0


def test_backend_is_overridable():
    assert envs.make("inverted_pendulum", backend="generalized")._env.backend == "generalized"
    with pytest.raises(ValueError, match="env.backend='physx' is unknown"):
        envs.make("inverted_pendulum", backend="physx")


def test_inverted_pendulum_terminates_when_the_pole_falls():
    env = make("inverted_pendulum")
    obs, state = jax.jit(env.reset)(jax.random.key(0))
    step = jax.jit(env.step)
    terminated, t = False, 0
    while not terminated and t < 200:
        obs, state, reward, terminated = step(jax.random.key(t), state, jnp.ones(1))  # full push one way
        assert float(reward) == 1.0
        t += 1
    assert terminated and abs(float(obs[1])) > 0.2 and t < 200
