"""PPO update: augmentation is a no-op for exactly symmetric nets, seeds vmap, every
variant solves the probe task, and the mirror variant is ppo plus rsl_rl's mirror loss
(symmrl.ppo.train)."""

import dataclasses
import functools
import time

import golden_record  # tests/golden_record.py (tests/ is on sys.path under pytest)
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl.envs import make
from symmrl.normalize import init_stats, update_stats
from symmrl.ppo.config import PPOConfig, VariantSpec
from symmrl.ppo.losses import Batch, act_on, mirror_loss, old_outputs
from symmrl.ppo.train import Trainer

TINY = PPOConfig(num_envs=8, num_steps=4, num_minibatches=2, num_epochs=1,
                 actor_hidden=(8,), critic_hidden=(8,), learning_rate=1e-3)


def _trainers(nets, cfg=TINY):
    env = make("probe", num_envs=cfg.num_envs)
    return (Trainer(env, cfg, VariantSpec(nets, False)),
            Trainer(env, cfg, VariantSpec(nets, True)))


def _loss_and_grad(nets, cfg=TINY):
    """``((loss, grad) without, (loss, grad) with augmentation)``, one jitted program (the
    equivariant nets' many small ops compile one by one when run eagerly: the weighted
    no-op test took 27 s, 7 s jitted, on 2 CPU cores)."""
    plain, aug = _trainers(nets, cfg)
    return jax.jit(functools.partial(_losses, plain, aug))()


def _losses(plain, aug):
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
    one = plain.group_batch(old_params, policy, value, flat)
    both = aug.group_batch(old_params, policy, value, flat)
    f_plain = jax.value_and_grad(lambda p: plain.minibatch_loss(p, policy, value, one)[0])
    f_aug = jax.value_and_grad(lambda p: aug.minibatch_loss(p, policy, value, both)[0])
    return f_plain(st.params), f_aug(st.params)


@pytest.mark.parametrize("norm", [False, True], ids=["weighted", "self-normalised"])
def test_augmentation_is_a_noop_for_equivariant_actor_and_invariant_critic(norm):
    cfg = dataclasses.replace(TINY, aug_weight_norm=norm)
    (l0, g0), (l1, g1) = _loss_and_grad("equivariant", cfg)
    np.testing.assert_allclose(l1, l0, rtol=1e-5, atol=1e-6)
    for a, b in zip(jax.tree.leaves(g0), jax.tree.leaves(g1), strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-6)


def test_augmentation_changes_loss_and_gradient_of_plain_mlps():
    (l0, g0), (l1, g1) = _loss_and_grad("mlp")
    assert abs(float(l1) - float(l0)) > 1e-4
    diff = max(float(jnp.abs(a - b).max())
               for a, b in zip(jax.tree.leaves(g0), jax.tree.leaves(g1), strict=True))
    assert diff > 1e-4


def _probe_samples(n=5):
    """``(obs [n, 6], critic_obs [n, 8], action [n, 2])`` of the probe task's shapes."""
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(3), 3)
    obs = jax.random.normal(k1, (n, 6))
    cobs = jnp.concatenate([obs, jax.random.uniform(k2, (n, 2))], -1)
    return obs, cobs, jax.random.normal(k3, (n, 2))


def test_mirrored_old_outputs_are_the_rollout_policy_at_the_mirrored_sample():
    """Element g of `group_batch` holds g·s, g·a and π_old(g·a | g·s), V_old(g·s) of a plain
    MLP (not a copy of the identity's numbers, which differ for it); element e keeps the
    rollout's."""
    plain, aug = _trainers("mlp")
    st = plain.init_seeds(0, 1)
    obs, cobs, act = _probe_samples()
    policy, value = plain.policy_fn(st.obs_stats), plain.value_fn(st.critic_stats)
    mean, log_std, logp, v = old_outputs(st.params, policy, value, obs, cobs, act)
    flat = Batch(obs, cobs, act, logp, v, mean, log_std, jnp.zeros(5), jnp.zeros(5))
    both = aug.group_batch(st.params, policy, value, flat)
    sym = aug.symmetry
    assert both.obs.shape == (2, 5, 6) and both.advantage.shape == (5,)
    np.testing.assert_array_equal(both.obs[0], obs)
    np.testing.assert_array_equal(both.obs[1], sym.obs(obs))
    np.testing.assert_array_equal(both.critic_obs[1], sym.critic_obs(cobs))
    np.testing.assert_array_equal(both.action[1], sym.action(act))
    m_mean, _, m_logp, m_v = old_outputs(st.params, policy, value, sym.obs(obs),
                                         sym.critic_obs(cobs), sym.action(act))
    np.testing.assert_array_equal(both.old_log_prob[0], logp)
    np.testing.assert_allclose(both.old_log_prob[1], m_logp, rtol=1e-6)
    np.testing.assert_allclose(both.old_value[1], m_v, rtol=1e-6)
    np.testing.assert_allclose(both.old_mean[1], m_mean, rtol=1e-6)
    assert float(jnp.abs(both.old_log_prob[1] - logp).max()) > 1e-3


def test_reference_aug_mode_copies_old_outputs_and_mirrors_the_means():
    """As the reference's ppo_augment.py: the mirrored copy keeps the original sample's
    log-prob and value, its mean is ρ_A μ and its std |ρ_A| σ, weight 1."""
    env = make("probe", num_envs=TINY.num_envs)
    plain = Trainer(env, TINY, "ppo")
    ref = Trainer(env, dataclasses.replace(TINY, aug_mode="reference"), "aug")
    st = plain.init_seeds(0, 1)
    obs, cobs, act = _probe_samples()
    policy, value = plain.policy_fn(st.obs_stats), plain.value_fn(st.critic_stats)
    params = jax.tree.map(lambda x: x + 0.3, st.params)  # σ not symmetric: log_std + 0.3
    params["actor"]["params"]["log_std"] = jnp.array([0.1, -0.4])
    mean, log_std, logp, v = old_outputs(params, policy, value, obs, cobs, act)
    flat = Batch(obs, cobs, act, logp, v, mean, log_std, jnp.zeros(5), jnp.zeros(5))
    g = ref.group_batch(params, policy, value, flat)
    sym = ref.symmetry
    np.testing.assert_array_equal(g.obs[1], sym.obs(obs))
    np.testing.assert_array_equal(g.action[1], sym.action(act))
    np.testing.assert_array_equal(g.old_log_prob[1], logp)  # copied, not π_old(g·a|g·s)
    np.testing.assert_array_equal(g.old_value[1], v)
    np.testing.assert_allclose(g.old_mean[1], sym.action(mean), rtol=1e-6)
    perm = np.abs(sym.action.elements[1].matrix)
    np.testing.assert_allclose(g.old_log_std[1], log_std @ perm.T, rtol=1e-6)
    np.testing.assert_array_equal(g.weight, np.ones((2, 5)))
    _, _, m_logp, _ = old_outputs(params, policy, value, sym.obs(obs), sym.critic_obs(cobs),
                                  sym.action(act))
    assert float(jnp.abs(m_logp - logp).max()) > 1e-3  # the two modes differ for an MLP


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


PROBE_GROUP = pytest.mark.xdist_group("probe_ppo")
"""The probe ppo run's programs (init, 10 updates) are compiled once for the tests that
train it (test_variant_solves_probe[ppo] and the mirror tests; tests/conftest.py's
session compile cache) when they share a worker."""

THRESHOLD = 20.0  # out of a maximum of 50 (reward <= 1 per step, 50-step episodes)


def _probe_case(case):
    """ppo shares its programs with the mirror tests (`PROBE_GROUP`); aug's self-normalised
    weights are `slow` (their surrogate: tests/test_losses.py; their no-op property:
    `test_augmentation_is_a_noop_...[self-normalised]`)."""
    marks = {"ppo": PROBE_GROUP, "aug-self-normalised": pytest.mark.slow}.get(case, ())
    return pytest.param(case, marks=marks)


@pytest.mark.parametrize("case", [_probe_case(c) for c in golden_record.PROBE_CASES])
def test_variant_solves_probe(case):
    """Each variant learns the probe task, and its parameters after 10 updates are the
    golden ones (tests/golden/probe_train.npz, recorded before the legged-robot layer was
    built). On the recording machine they are bit-identical after 10 and after 60
    updates. On another CPU (an AVX2-only EPYC, session 17) the last-bit differences of
    XLA's CPU code are 1.6e-6 at most after 10 updates, and 50 more updates of training
    amplify them to 2-4e-2, so only the 10-update record is compared, to 1e-5; a change
    of the update's logic moves those parameters by far more. Compiled unoptimised (the
    default suite) aug differs from the optimised record by up to 2.4e-4 after 10 updates,
    so the suite compares against ``probe_train.O0.npz``, recorded unoptimised by the code
    that reproduced ``probe_train.npz`` optimised (`golden_record.path`)."""
    t0 = time.time()
    returns, states = golden_record.probe_run(case)
    first, last = float(np.nanmean(returns[:3])), float(np.nanmean(returns[-5:]))
    print(f"{case}: return first 3 updates {first:.1f}, last 5 {last:.1f}, "
          f"{time.time() - t0:.0f} s")
    assert first < 10.0, first  # the initial (random) policy
    assert last > THRESHOLD, (first, last)
    want = golden_record.load("probe_train.npz")  # its .O0 twin in the default suite
    got = golden_record.probe_record(case, states)
    keys = [k for k in want if k.startswith(f"{case}.10.")]
    assert keys and set(keys) <= set(got)
    for k in keys:
        np.testing.assert_allclose(got[k], want[k], rtol=1e-5, atol=1e-5, err_msg=k)
    print(f"{case}: golden max abs error "
          f"{max(float(np.abs(got[k] - want[k]).max()) for k in keys):.3g}")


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


def test_rollout_values_are_the_critic_at_each_step_and_its_final_observation():
    """Values are computed after the scan: V(critic_obs_t) and V(final_critic_obs_t),
    the latter differing from V(critic_obs_{t+1}) exactly where an episode ended."""
    from symmrl.ppo.rollout import rollout

    env = make("probe", num_envs=TINY.num_envs)
    tr_ = Trainer(env, TINY, "ppo")
    st = tr_.init_seeds(0, 1)
    policy, value = tr_.policy_fn(st.obs_stats), tr_.value_fn(st.critic_stats)
    steps = 60  # probe episodes are 50 steps: some end inside the rollout
    _, tr = jax.jit(lambda s, k: rollout(env, policy, value, st.params, s, k, steps))(
        st.env_state, jax.random.PRNGKey(1))
    finals, s, step = [], st.env_state, jax.jit(env.step)  # replay the rollout's actions
    for a in tr.action:
        s = step(s, a)
        finals.append(s.info["final_critic_obs"])
    final = jnp.stack(finals)
    np.testing.assert_allclose(tr.value, jax.vmap(lambda c: value(st.params, c))(tr.critic_obs),
                               rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(tr.next_value, jax.vmap(lambda c: value(st.params, c))(final),
                               rtol=1e-5, atol=1e-6)
    done = np.asarray(jnp.maximum(tr.terminated, tr.truncated))[:-1] > 0
    assert done.any() and (~done).any()
    inside = np.asarray(tr.next_value[:-1])[~done]
    np.testing.assert_allclose(inside, np.asarray(tr.value[1:])[~done], rtol=1e-5, atol=1e-6)
    assert np.abs(np.asarray(tr.next_value[:-1])[done] - np.asarray(tr.value[1:])[done]).max() > 1e-4


def test_minibatches_split_one_shuffle_consistently_across_group_images():
    plain, aug = _trainers("mlp")
    n = TINY.batch_size
    flat = Batch(*(jnp.arange(n, dtype=jnp.float32).reshape(n, *([1] * k)) * jnp.ones(shape)
                   for k, shape in ((1, (6,)), (1, (8,)), (1, (2,)), (0, ()), (0, ()),
                                    (1, (2,)), (1, (2,)), (0, ()), (0, ()))))
    groups = flat._replace(**{f: jnp.stack([getattr(flat, f), -getattr(flat, f)])
                              for f in ("obs", "critic_obs", "action", "old_log_prob",
                                        "old_value", "old_mean", "old_log_std")})
    perm = jax.random.permutation(jax.random.PRNGKey(4), n)
    mbs = aug.minibatches(groups, perm)
    m = TINY.num_minibatches
    assert mbs.obs.shape == (m, 2, n // m, 6) and mbs.advantage.shape == (m, n // m)
    ids = np.asarray(mbs.advantage)
    np.testing.assert_array_equal(ids.reshape(-1), np.asarray(perm))  # every sample once
    for f in Batch._fields:  # every leaf of a sample is that sample's, in every image
        if getattr(groups, f) is None:
            assert getattr(mbs, f) is None
            continue
        x = np.asarray(getattr(mbs, f))
        if f in ("advantage", "returns"):
            np.testing.assert_array_equal(x, ids)
            continue
        x = x.reshape(*x.shape[:3], -1)
        np.testing.assert_array_equal(x[:, 0], np.broadcast_to(ids[..., None], x[:, 0].shape))
        np.testing.assert_array_equal(x[:, 1], -x[:, 0])


def test_episode_stats_average_end_metrics_over_the_episodes_that_ended():
    """``end/<name>`` env metrics are read at episodes' last steps only; others are not
    episode statistics."""
    from types import SimpleNamespace

    from symmrl.ppo.rollout import episode_stats

    # [T=3, B=2]: env 0 terminates at t=1, env 1 is truncated at t=2; the flag counts
    # only at those two steps: 1 and 0 (the mean over all steps would be 4/6)
    term = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    trunc = jnp.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    flag = jnp.array([[1.0, 1.0], [1.0, 0.0], [1.0, 0.0]])
    tr = SimpleNamespace(terminated=term, truncated=trunc, episode_return=flag * 2,
                         episode_length=jnp.full((3, 2), 5.0),
                         metrics={"end/early": flag, "term/contact": flag})
    out = episode_stats(tr)
    assert float(out["episode/count"]) == 2 and float(out["episode/terminated_frac"]) == 0.5
    assert float(out["episode/early"]) == 0.5
    assert "episode/term/contact" not in out and "episode/contact" not in out
    none = episode_stats(SimpleNamespace(**{**vars(tr), "terminated": term * 0,
                                            "truncated": trunc * 0}))
    assert np.isnan(float(none["episode/early"]))


def _mirror_loss_fn(trainer, obs):
    """``params -> mirror loss`` at ``obs`` with a non-trivial (symmetric) normaliser."""
    stats = update_stats(init_stats(obs.shape[-1]), 2.0 * obs + 0.3, trainer.symmetry.obs)
    params = jax.jit(trainer.ac.init)(jax.random.PRNGKey(0))
    return params, lambda p: mirror_loss(p, obs, trainer.policy_fn(stats), trainer.group)


def test_mirror_loss_is_zero_for_eqic_and_shrinks_under_its_gradient_for_an_mlp():
    env = make("probe", num_envs=TINY.num_envs)
    obs = _probe_samples(64)[0]
    params, loss = _mirror_loss_fn(Trainer(env, TINY, "eqic"), obs)
    assert float(jax.jit(loss)(params)) < 1e-12  # exactly equivariant: float rounding only
    params, loss = _mirror_loss_fn(Trainer(env, TINY, "mirror"), obs)
    loss = jax.jit(loss)
    first = float(loss(params))
    assert first > 1e-2, first  # a random MLP is not equivariant
    step = jax.jit(lambda p: jax.tree.map(lambda x, g: x - 0.5 * g, p, jax.grad(loss)(p)))
    for _ in range(20):  # plain gradient descent on the mirror loss alone
        params = step(params)
    last = float(loss(params))
    print(f"mirror loss of a random MLP {first:.3g}, after 20 SGD steps {last:.3g}")
    assert last < first / 10, (first, last)


def _probe_train(variant, mirror_loss_coef=None, calls=golden_record.PROBE_CALLS):
    """Trains on the probe task as `golden_record.probe_run` does (64 envs, (32, 32) nets,
    seed 0, `calls` calls of 10 updates, 6 by default; the same programs for ppo). Returns
    a dict of host copies: the initial params, the state and metrics after the first call,
    the final state, the per-update returns, and the trainer."""
    overrides = {} if mirror_loss_coef is None else {"mirror_loss_coef": mirror_loss_coef}
    cfg = PPOConfig(num_envs=64, num_steps=24, learning_rate=1e-3, actor_hidden=(32, 32),
                    critic_hidden=(32, 32), **overrides)
    tr = Trainer(make("probe", num_envs=cfg.num_envs), cfg, variant)
    st, run, returns = tr.init_seeds(0, 1), tr.runner(golden_record.PROBE_UPDATES_PER_CALL), []
    out = {"trainer": tr, "init": jax.device_get(st.params)}
    for call in range(calls):
        st, m = run(st)  # the runner donates its input state: keep host copies
        returns.append(np.asarray(m["episode/return"]))
        if call == 0:
            out["first"], out["first_metrics"] = jax.device_get((st, m))
    out["final"], out["returns"] = jax.device_get(st), np.concatenate(returns)
    return out


@pytest.fixture(scope="module")
def probe_train():
    """`_probe_train`, memoised for the module's tests."""
    return functools.cache(_probe_train)


def _leaves(tree):
    return {jax.tree_util.keystr(k): v for k, v in jax.tree_util.tree_leaves_with_path(tree)}


@PROBE_GROUP
def test_mirror_with_zero_coefficient_is_ppo_bit_for_bit(probe_train):
    """mirror with mirror_loss_coef = 0 gives ppo's parameters exactly after the first
    call (10 updates): the variant is ppo plus the term, which it computes and logs."""
    ppo, zero = probe_train("ppo", calls=1), probe_train("mirror", 0.0, calls=1)
    assert "loss/mirror" not in ppo["first_metrics"]
    assert float(zero["first_metrics"]["loss/mirror"].min()) > 1e-3
    got, want = _leaves(zero["first"].params), _leaves(ppo["first"].params)
    assert got.keys() == want.keys()
    for k in want:
        np.testing.assert_array_equal(got[k], want[k], err_msg=k)
    start = _leaves(ppo["init"])
    assert all(not np.array_equal(want[k], start[k]) for k in want)  # the updates moved them


def _equivariance_error(tr, st):
    """mean |μ(g·s) − g·μ(s)| / mean |μ(s)| of the policy's means at the envs' current
    observations (one per env, spread over the episodes)."""
    policy, g = tr.policy_fn(st.obs_stats), jax.tree.map(lambda x: x[1], tr.group)
    obs = st.env_state.obs
    mean = policy(st.params, obs)[0]
    mean_g = policy(st.params, act_on(obs, g.obs_perm, g.obs_sign))[0]
    err = jnp.linalg.norm(mean_g - act_on(mean, g.action_perm, g.action_sign), axis=-1)
    return float(err.mean() / jnp.linalg.norm(mean, axis=-1).mean())


@PROBE_GROUP
@pytest.mark.slow  # ~20 s on 2 cores (since session 18: CI's 10 minutes); the default
# suite keeps the variant's definition (above) and its loss (test_mirror_loss_is_zero_...)
def test_mirror_variant_solves_probe_and_is_more_equivariant_than_ppo(probe_train):
    """--variant mirror (default coefficient) learns the probe task, and its final policy's
    equivariance error is below ppo's at the same seed and steps (measured, seed 0: 0.31
    against 0.53; seeds 0-4: 0.21-0.31 against 0.53-1.08)."""
    errors = {}
    for variant in ("ppo", "mirror"):
        run = probe_train(variant)
        errors[variant] = _equivariance_error(run["trainer"], run["final"])
        last = float(np.nanmean(run["returns"][-5:]))
        print(f"{variant}: return last 5 updates {last:.1f}, equivariance error "
              f"{errors[variant]:.3f}")
        assert last > THRESHOLD, (variant, last)
    assert errors["mirror"] < 0.75 * errors["ppo"], errors
