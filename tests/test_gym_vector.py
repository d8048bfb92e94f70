"""GymVectorEnv: the Gymnasium vector API over a task, same numbers as the VecEnv."""

import gymnasium as gym
import jax
import numpy as np
import pytest

from symmrl.envs import make
from symmrl.envs.gym_vector import GymVectorEnv


def test_matches_the_vec_env_and_reports_final_obs():
    genv = GymVectorEnv("probe", num_envs=4, episode_length=5)
    assert isinstance(genv, gym.vector.VectorEnv)
    assert genv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, info = genv.reset(seed=3)
    assert obs.shape == (4, genv.single_observation_space.shape[0]) and obs.dtype == np.float32
    assert genv.observation_space.shape == obs.shape
    venv = make("probe", num_envs=4, episode_length=5)
    s, step = venv.reset(jax.random.PRNGKey(3)), jax.jit(venv.step)  # jitted like genv
    np.testing.assert_array_equal(obs, np.asarray(s.obs))
    rng = np.random.default_rng(0)
    for t in range(5):
        a = rng.normal(size=genv.action_space.shape).astype(np.float32)
        obs, reward, term, trunc, info = genv.step(a)
        s = step(s, a)
        np.testing.assert_array_equal(obs, np.asarray(s.obs))
        np.testing.assert_array_equal(reward, np.asarray(s.reward))
        assert term.dtype == bool and trunc.dtype == bool
    assert trunc.all(), "episode_length=5: every env is truncated at step 5"
    assert info["_final_obs"].all()
    final = np.stack(info["final_obs"])
    np.testing.assert_array_equal(final, np.asarray(s.info["final_obs"]))
    assert not np.array_equal(final, obs)  # obs already belongs to the new episode
    assert genv.symmetry.obs.size == obs.shape[1]


def test_errors():
    genv = GymVectorEnv("probe", num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        genv.step(np.zeros((2, 2), np.float32))
    genv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        genv.step(np.zeros((3, 2), np.float32))
    with pytest.raises((ValueError, KeyError), match="probe"):
        GymVectorEnv("nope", num_envs=2)
