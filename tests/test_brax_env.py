"""symmrl.envs.brax_env: the brax mapping of a symmrl task, the JAX shim, brax PPO on probe."""

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl.envs import brax_env, make
from symmrl.envs.brax_env import BraxEnv


def test_mapping_matches_symmrl_vec_env():
    """Same keys and actions: brax obs/reward/done equal symmrl's VecEnv; the time limit
    shows as done + truncation, episode metrics sum the episode."""
    n, limit = 4, 5
    env = BraxEnv("probe", episode_length=limit)
    vec = make("probe", num_envs=n, episode_length=limit)
    key = jax.random.PRNGKey(0)
    s = jax.jit(env.reset)(jax.random.split(key, n))
    v = jax.jit(vec.reset)(key)  # VecEnv splits the key into the same n keys
    assert env.observation_size == {"state": (6,), "privileged_state": (8,)}
    assert env.action_size == 2 and env.episode_length == limit
    assert set(s.obs) == set(brax_env.OBS_KEYS)
    step, vec_step = jax.jit(env.step), jax.jit(vec.step)
    actions = jax.random.uniform(jax.random.PRNGKey(1), (limit + 2, n, 2), minval=-1, maxval=1)
    rewards = []
    for t in range(limit + 2):
        s, v = step(s, actions[t]), vec_step(v, actions[t])
        np.testing.assert_allclose(s.obs["state"], v.obs, atol=1e-6)
        np.testing.assert_allclose(s.obs["privileged_state"], v.critic_obs, atol=1e-6)
        np.testing.assert_allclose(s.reward, v.reward, atol=1e-6)
        done = np.maximum(v.terminated, v.truncated)
        np.testing.assert_array_equal(s.done, done)
        np.testing.assert_array_equal(s.info["truncation"], v.truncated)
        rewards.append(np.asarray(s.reward))
        if t == limit - 1:  # the time limit; nothing terminates in 5 probe steps
            assert np.all(s.done == 1) and np.all(s.info["truncation"] == 1)
            np.testing.assert_array_equal(s.info["steps"], limit)
            np.testing.assert_allclose(s.info["episode_metrics"]["sum_reward"],
                                       np.sum(rewards, 0), rtol=1e-5)
            np.testing.assert_allclose(s.info["episode_metrics"]["reward/goal"],
                                       np.sum(rewards, 0), rtol=1e-5)
            np.testing.assert_array_equal(s.info["episode_metrics"]["length"], limit)
        elif t < limit - 1:
            assert np.all(s.done == 0) and np.all(s.info["truncation"] == 0)
    # the next episode's sums restarted after the reset
    np.testing.assert_allclose(s.info["episode_metrics"]["sum_reward"],
                               np.sum(rewards[limit:], 0), rtol=1e-5)
    np.testing.assert_array_equal(s.info["steps"], 2)


def test_one_key_is_one_unbatched_env():
    env = BraxEnv("probe")
    s = env.reset(jax.random.PRNGKey(0))
    assert s.obs["state"].shape == (6,) and s.reward.shape == ()
    s = env.step(s, jnp.zeros(2))
    assert s.obs["privileged_state"].shape == (8,) and s.done.shape == ()
    with pytest.raises(ValueError, match=r"keys \[B, 2\] or one key \[2\]"):
        env.reset(jnp.zeros((2, 3, 2), jnp.uint32))


def test_device_put_replicated_shim(monkeypatch):
    """Installed only where JAX lacks it; replicates along a new leading device axis."""
    own = object()
    monkeypatch.setattr(jax, "device_put_replicated", own, raising=False)
    assert brax_env.install_device_put_replicated() is False
    assert jax.device_put_replicated is own
    monkeypatch.delattr(jax, "device_put_replicated")
    assert brax_env.install_device_put_replicated() is True
    assert jax.device_put_replicated is brax_env.device_put_replicated
    devices = jax.local_devices()
    out = jax.device_put_replicated({"a": jnp.arange(3.0), "b": 2}, devices)
    assert out["a"].shape == (len(devices), 3) and out["b"].shape == (len(devices),)
    np.testing.assert_array_equal(out["a"][0], [0.0, 1.0, 2.0])


@pytest.mark.slow
def test_brax_ppo_learns_probe():
    """brax's own PPO through BraxEnv (wrap_env=False, the two obs keys): 20 updates of
    64 envs x 24 steps lift the deterministic eval return from that of the initial policy
    (8 on the probe task) to over 25 (a good policy earns about 40 in 50 steps).
    About 18 s on 2 CPU cores, most of it compilation."""
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo

    env = BraxEnv("probe")
    curve = []
    make_networks = functools.partial(
        ppo_networks.make_ppo_networks, policy_obs_key="state",
        value_obs_key="privileged_state", policy_hidden_layer_sizes=(32, 32),
        value_hidden_layer_sizes=(32, 32))
    t0 = time.monotonic()
    _, params, _ = ppo.train(
        env, num_timesteps=30_720, wrap_env=False, num_envs=64,
        episode_length=env.episode_length, unroll_length=24, batch_size=16, num_minibatches=4,
        num_updates_per_batch=5, learning_rate=1e-3, entropy_cost=1e-3, discounting=0.97,
        normalize_observations=True, network_factory=make_networks, num_evals=2,
        num_eval_envs=64, deterministic_eval=True, seed=0,
        progress_fn=lambda step, m: curve.append((step, float(m["eval/episode_reward"]))))
    print(f"brax PPO on probe: {curve} in {time.monotonic() - t0:.1f} s")
    (s0, before), (s1, after) = curve
    assert s0 == 0 and s1 >= 30_720
    assert after > 25.0 and after > 2 * before, curve
