"""PPO update: augmentation is a no-op for exactly symmetric nets, seeds vmap, and every
variant solves the probe task (symmrl.ppo.train)."""

import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl.envs import make
from symmrl.normalize import update_stats
from symmrl.ppo.config import PPOConfig, VariantSpec
from symmrl.ppo.losses import Batch, old_outputs
from symmrl.ppo.train import Trainer

TINY = PPOConfig(num_envs=8, num_steps=4, num_minibatches=2, num_epochs=1,
                 actor_hidden=(8,), critic_hidden=(8,), learning_rate=1e-3)


def _trainers(nets):
    env = make("probe", num_envs=TINY.num_envs)
    return (Trainer(env, TINY, VariantSpec(nets, False)),
            Trainer(env, TINY, VariantSpec(nets, True)))


def _loss_and_grad(nets):
    plain, aug = _trainers(nets)
    key = jax.random.PRNGKey(0)
    _, k2, k3, k4, k5 = jax.random.split(key, 5)
    st = plain.init_seeds(0, 1)
    n = 16
    obs = 2.0 * jax.random.normal(k2, (n, 6)) + 0.3
    cobs = jnp.concatenate([obs, jax.random.uniform(k3, (n, 2))], -1)
    act = jax.random.normal(k4, (n, 2))
    # non-trivial (symmetric) normalisers, fitted to asymmetric data
    obs_stats = update_stats(st.obs_stats, obs, plain.symmetry.obs)
    critic_stats = update_stats(st.critic_stats, cobs, plain.symmetry.critic_obs)
    policy, value = plain.policy_fn(obs_stats), plain.value_fn(critic_stats)
    # old (rollout) params differ from the current ones, so ratios are not 1
    old_params = jax.tree.map(lambda x: x + 0.05 * jax.random.normal(k5, x.shape), st.params)
    mean, log_std, logp, v = old_outputs(old_params, policy, value, obs, cobs, act)
    flat = Batch(obs, cobs, act, logp, v, mean, log_std,
                 advantage=jax.random.normal(k2, (n,)), returns=jax.random.normal(k3, (n,)))
    one = flat._replace(old_log_prob=logp[None], old_value=v[None], old_mean=mean[None],
                        old_log_std=log_std[None])
    both = aug.old_group_outputs(old_params, policy, value, flat)
    f_plain = jax.jit(jax.value_and_grad(lambda p: plain.minibatch_loss(p, policy, value, one)[0]))
    f_aug = jax.jit(jax.value_and_grad(lambda p: aug.minibatch_loss(p, policy, value, both)[0]))
    return f_plain(st.params), f_aug(st.params)


def test_augmentation_is_a_noop_for_equivariant_actor_and_invariant_critic():
    (l0, g0), (l1, g1) = _loss_and_grad("equivariant")
    np.testing.assert_allclose(l1, l0, rtol=1e-5, atol=1e-6)
    for a, b in zip(jax.tree.leaves(g0), jax.tree.leaves(g1), strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-6)


def test_augmentation_changes_loss_and_gradient_of_plain_mlps():
    (l0, g0), (l1, g1) = _loss_and_grad("mlp")
    assert abs(float(l1) - float(l0)) > 1e-4
    diff = max(float(jnp.abs(a - b).max())
               for a, b in zip(jax.tree.leaves(g0), jax.tree.leaves(g1), strict=True))
    assert diff > 1e-4


def test_mirrored_old_outputs_are_the_rollout_policy_at_the_mirrored_sample():
    """Element g of `old_group_outputs` is π_old(g·a | g·s), V_old(g·s) of a plain MLP (not
    a copy of the identity's numbers, which differ for it); element e keeps the rollout's."""
    plain, aug = _trainers("mlp")
    st = plain.init_seeds(0, 1)
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(3), 3)
    obs = jax.random.normal(k1, (5, 6))
    cobs = jnp.concatenate([obs, jax.random.uniform(k2, (5, 2))], -1)
    act = jax.random.normal(k3, (5, 2))
    policy, value = plain.policy_fn(st.obs_stats), plain.value_fn(st.critic_stats)
    mean, log_std, logp, v = old_outputs(st.params, policy, value, obs, cobs, act)
    flat = Batch(obs, cobs, act, logp, v, mean, log_std, jnp.zeros(5), jnp.zeros(5))
    both = aug.old_group_outputs(st.params, policy, value, flat)
    sym = aug.symmetry
    m_mean, _, m_logp, m_v = old_outputs(st.params, policy, value, sym.obs(obs),
                                         sym.critic_obs(cobs), sym.action(act))
    np.testing.assert_array_equal(both.old_log_prob[0], logp)
    np.testing.assert_allclose(both.old_log_prob[1], m_logp, rtol=1e-6)
    np.testing.assert_allclose(both.old_value[1], m_v, rtol=1e-6)
    np.testing.assert_allclose(both.old_mean[1], m_mean, rtol=1e-6)
    assert float(jnp.abs(both.old_log_prob[1] - logp).max()) > 1e-3


def test_seeds_are_independent_and_vmapped():
    env = make("probe", num_envs=TINY.num_envs)
    tr = Trainer(env, TINY, "ppo")
    st = tr.init_seeds(3, 2)
    assert st.env_state.obs.shape == (2, TINY.num_envs, 6)
    st, m = tr.runner(2, seeds=2)(st)
    assert m["loss/value"].shape == (2, 2)
    assert np.asarray(st.update).tolist() == [2, 2]
    a, b = (jax.tree.map(lambda x, i=i: x[i], st.params) for i in (0, 1))
    assert not np.allclose(jax.tree.leaves(a)[0], jax.tree.leaves(b)[0])


PROBE = PPOConfig(num_envs=64, num_steps=24, learning_rate=1e-3, actor_hidden=(32, 32),
                  critic_hidden=(32, 32))
UPDATES = 60
THRESHOLD = 20.0  # out of a maximum of 50 (reward <= 1 per step, 50-step episodes)


@pytest.mark.parametrize("variant", ["ppo", "aug", "eqic"])
def test_variant_solves_probe(variant):
    env = make("probe", num_envs=PROBE.num_envs)
    tr = Trainer(env, PROBE, variant)
    t0 = time.time()
    st = tr.init_seeds(0, 1)
    run = tr.runner(10)
    returns = []
    for _ in range(UPDATES // 10):
        st, m = run(st)
        returns.append(np.asarray(m["episode/return"]))
    returns = np.concatenate(returns)
    first, last = float(np.nanmean(returns[:3])), float(np.nanmean(returns[-5:]))
    print(f"{variant}: return first 3 updates {first:.1f}, last 5 {last:.1f}, "
          f"{time.time() - t0:.0f} s")
    assert first < 10.0, first  # the initial (random) policy
    assert last > THRESHOLD, (first, last)


def test_random_episode_start_spreads_the_time_limit_counters():
    env = make("probe", num_envs=64)
    on = Trainer(env, TINY.__class__(**{**TINY.__dict__, "num_envs": 64}), "ppo")
    off = Trainer(env, TINY.__class__(**{**TINY.__dict__, "num_envs": 64,
                                          "random_episode_start": False}), "ppo")
    steps_on = np.asarray(on.init_seeds(0, 1).env_state.info["episode_step"])
    steps_off = np.asarray(off.init_seeds(0, 1).env_state.info["episode_step"])
    assert (steps_off == 0).all()
    assert steps_on.min() >= 0 and steps_on.max() < env.episode_length
    assert len(np.unique(steps_on)) > 10
