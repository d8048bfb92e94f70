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
    n, limit, steps = 4, 5, 7
    env = BraxEnv("probe", episode_length=limit)
    vec = make("probe", num_envs=n, episode_length=limit)
    assert env.observation_size == {"state": (6,), "privileged_state": (8,)}
    assert env.action_size == 2 and env.episode_length == limit

    @jax.jit
    def rollout(key, actions):  # both envs in one program: one compilation
        def f(carry, a):
            s, v = carry
            s, v = env.step(s, a), vec.step(v, a)
            return (s, v), (s.obs, s.reward, s.done, s.info, v)

        first = (env.reset(jax.random.split(key, n)), vec.reset(key))  # the same n keys
        return first, jax.lax.scan(f, first, actions)[1]

    actions = jax.random.uniform(jax.random.PRNGKey(1), (steps, n, 2), minval=-1, maxval=1)
    (s0, v0), (obs, reward, done, info, v) = rollout(jax.random.PRNGKey(0), actions)
    assert set(s0.obs) == set(brax_env.OBS_KEYS)
    np.testing.assert_array_equal(s0.obs["state"], v0.obs)
    np.testing.assert_array_equal(obs["state"], v.obs)
    np.testing.assert_array_equal(obs["privileged_state"], v.critic_obs)
    np.testing.assert_array_equal(reward, v.reward)
    np.testing.assert_array_equal(done, np.maximum(v.terminated, v.truncated))
    np.testing.assert_array_equal(info["truncation"], v.truncated)
    # nothing terminates in 5 probe steps: the time limit ends every episode at step 5
    np.testing.assert_array_equal(done[:, 0], [0, 0, 0, 0, 1, 0, 0])
    np.testing.assert_array_equal(info["truncation"], done)
    np.testing.assert_array_equal(info["steps"][:, 0], [1, 2, 3, 4, 5, 1, 2])
    em = info["episode_metrics"]
    np.testing.assert_allclose(em["sum_reward"][limit - 1], reward[:limit].sum(0), rtol=1e-5)
    np.testing.assert_allclose(em["reward/goal"][limit - 1], reward[:limit].sum(0), rtol=1e-5)
    np.testing.assert_array_equal(em["length"][limit - 1], limit)
    # the next episode's sums restarted after the reset
    np.testing.assert_allclose(em["sum_reward"][-1], reward[limit:].sum(0), rtol=1e-5)
    np.testing.assert_allclose(em["distance"][-1], v.metrics["distance"][limit:].sum(0),
                               rtol=1e-5)


def test_one_key_is_one_unbatched_env():
    env = BraxEnv("probe")
    s = jax.eval_shape(env.reset, jax.random.PRNGKey(0))  # traced, not compiled
    assert s.obs["state"].shape == (6,) and s.reward.shape == ()
    s = jax.eval_shape(env.step, s, jax.ShapeDtypeStruct((2,), jnp.float32))
    assert s.obs["privileged_state"].shape == (8,) and s.done.shape == ()
    with pytest.raises(ValueError, match=r"keys \[B, 2\] or one key \[2\]"):
        env.reset(jnp.zeros((2, 3, 2), jnp.uint32))


def test_episode_sums_keep_the_named_metrics():
    """``episode_sums`` trims ``info["episode_metrics"]`` to the return, the length and
    the named metrics (what brax's training-metrics logger brings to the host)."""
    env = BraxEnv("probe", episode_sums=("distance",))
    s = jax.eval_shape(env.reset, jnp.zeros((2, 2), jnp.uint32))
    s = jax.eval_shape(env.step, s, jax.ShapeDtypeStruct((2, 2), jnp.float32))
    assert set(s.info["episode_metrics"]) == {"sum_reward", "length", "distance"}
    assert set(s.metrics) > {"distance"}  # the per-step metrics are all still there
    none = BraxEnv("probe", episode_sums=())
    s = jax.eval_shape(none.reset, jnp.zeros((2, 2), jnp.uint32))
    assert set(s.info["episode_metrics"]) == {"sum_reward", "length"}
    with pytest.raises(ValueError, match="unknown metric.*distanse.*choose from: .*distance"):
        jax.eval_shape(BraxEnv("probe", episode_sums=("distanse",)).reset,
                       jnp.zeros((2, 2), jnp.uint32))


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


def test_device_put_replicated_feeds_pmap_without_a_recompile():
    """A pmapped function given the shim's copy, then its own output, compiles once (a
    copy of another sharding made brax's training_epoch compile twice)."""
    compiles = []

    def listen(event, seconds, **_):
        if event == "/jax/core/compile/backend_compile_duration":
            compiles.append(seconds)

    x = brax_env.device_put_replicated({"a": jnp.arange(3.0)}, jax.local_devices())
    f = jax.pmap(lambda t: jax.tree.map(lambda v: v + 1.0, t), axis_name="i",
                 donate_argnums=0)  # as brax's training_epoch
    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        x = f(x)
        first = len(compiles)
        for _ in range(2):
            x = f(x)
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert first >= 1 and len(compiles) == first, compiles
    np.testing.assert_array_equal(x["a"][0], [3.0, 4.0, 5.0])


@pytest.mark.slow
def test_brax_ppo_learns_probe():
    """brax's own PPO through BraxEnv (wrap_env=False, the two obs keys): 20 updates of
    64 envs x 24 steps lift the deterministic eval return from that of the initial policy
    (8 on the probe task) to over 25 (a good policy earns about 40 in 50 steps).
    14-22 s on 2 shared CPU cores, most of it compilation (hence slow)."""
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
