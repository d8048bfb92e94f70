"""The learning-recipe options of `PPOConfig`: std parameterisation, weight init, the
actor's output scale, observation normalisation on/off, the reference aug mode and the
diagnostics they are judged by (symmrl.nets, symmrl.ppo.train)."""

import dataclasses
import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl import symmetry as S
from symmrl.envs import make
from symmrl.nets import make_actor_critic
from symmrl.ppo.config import PPOConfig
from symmrl.ppo.train import Trainer

TINY = PPOConfig(num_envs=8, num_steps=4, num_minibatches=2, num_epochs=1,
                 actor_hidden=(8,), critic_hidden=(8,), learning_rate=1e-3)
OBS = S.SignedPerm.concat([S.polar_vector(), S.quadruped_joints()])  # 15 dims
SYM = S.MDPSymmetry(OBS, OBS, S.quadruped_joints())


def _x(n=2048, seed=1):
    return jax.random.normal(jax.random.PRNGKey(seed), (n, OBS.size))


@pytest.mark.parametrize("kind", ["mlp", "equivariant"])
def test_raw_std_parameter_is_sigma_and_clamped(kind):
    ac = make_actor_critic(kind, SYM, (16,), (8,), init_std=0.5, std_param="raw")
    p = ac.init(jax.random.PRNGKey(0))
    name = "std" if kind == "mlp" else "std_free"
    leaf = p["actor"]["params"][name]
    np.testing.assert_allclose(leaf, 0.5)
    _, log_std = ac.actor_apply(p["actor"], _x(4))
    np.testing.assert_allclose(log_std, math.log(0.5), rtol=1e-6)
    neg = jax.tree.map(lambda x: x, p)
    neg["actor"]["params"][name] = -jnp.ones_like(leaf)  # an Adam step past zero
    _, log_std = ac.actor_apply(neg["actor"], _x(4))
    np.testing.assert_allclose(log_std, math.log(1e-3), rtol=1e-6)
    # the gradient of log σ w.r.t. the raw parameter is 1/σ (2 at σ = 0.5), not 1
    g = jax.grad(lambda q: ac.actor_apply({"params": {**p["actor"]["params"], name: q}},
                                          _x(4))[1].sum())(leaf)
    np.testing.assert_allclose(g, 2.0 * (12 / leaf.size), rtol=1e-5)


@pytest.mark.parametrize("std_param, weight_init", [("log", "torch"), ("raw", "lecun")])
def test_equivariant_actor_exact_under_every_option(std_param, weight_init):
    ac = make_actor_critic("equivariant", SYM, (32, 16), (16,), std_param=std_param,
                           weight_init=weight_init, actor_out_scale=0.1, init_std=0.7)
    p = ac.init(jax.random.PRNGKey(0))
    x = _x(64)
    m, ls = ac.actor_apply(p["actor"], x)
    mm, lsm = ac.actor_apply(p["actor"], OBS(x))
    assert float(jnp.abs(mm - SYM.action(m)).max()) < 1e-5
    np.testing.assert_array_equal(lsm, jnp.abs(SYM.action.elements[1].matrix) @ ls)
    v = ac.critic_apply(p["critic"], x)
    assert float(jnp.abs(ac.critic_apply(p["critic"], OBS(x)) - v).max()) < 1e-5
    dense, dp = ac.export_dense(p)  # the export keeps the std's parameterisation
    dm, dls = dense.actor_apply(dp["actor"], x)
    assert float(jnp.abs(dm - m).max()) < 1e-5
    np.testing.assert_array_equal(dls, ls)


@pytest.mark.parametrize("kind", ["mlp", "equivariant"])
def test_torch_init_and_output_scale_shrink_the_initial_means(kind):
    """PyTorch's nn.Linear init has a third of lecun's kernel variance per layer: the
    initial action means vary across states about 6x less (4 layers); actor_out_scale
    multiplies the last layer, so the means scale with it exactly."""
    spread = {}
    for wi, scale in (("lecun", 1.0), ("torch", 1.0), ("torch", 0.01)):
        ac = make_actor_critic(kind, SYM, (512, 256, 128), (16,), weight_init=wi,
                               actor_out_scale=scale)
        m, _ = jax.jit(lambda k: ac.actor_apply(ac.init(k)["actor"], _x()))(jax.random.PRNGKey(0))
        spread[wi, scale] = float(m.std(0).mean())
    assert 0.35 < spread["lecun", 1.0] < 0.8, spread
    assert 0.04 < spread["torch", 1.0] < 0.15, spread
    np.testing.assert_allclose(spread["torch", 0.01], 0.01 * spread["torch", 1.0], rtol=0.05)
    ac = make_actor_critic(kind, SYM, (16,), (16,), weight_init="torch")
    p = ac.init(jax.random.PRNGKey(0))
    biases = [x for path, x in jax.tree_util.tree_leaves_with_path(p)
              if "bias" in jax.tree_util.keystr(path)]
    assert all(float(jnp.abs(b).max()) > 0 for b in biases)  # uniform, not zero


def test_bad_option_names_are_errors_naming_the_allowed_values():
    for field, bad, allowed in [("std_param", "exp", "'log', 'raw'"),
                                ("weight_init", "he", "'lecun', 'torch'"),
                                ("aug_mode", "x", "'minibatch', 'reference'")]:
        with pytest.raises(ValueError, match=re.escape(
                f"PPOConfig.{field} must be one of [{allowed}]; got '{bad}'")):
            PPOConfig(**{field: bad})
    with pytest.raises(ValueError, match="actor_out_scale must be > 0"):
        PPOConfig(actor_out_scale=0.0)
    with pytest.raises(ValueError, match="unknown std_param 'exp'"):
        make_actor_critic("mlp", SYM, (8,), (8,), std_param="exp")
    with pytest.raises(ValueError, match="unknown init 'he'; choose one of: lecun, torch"):
        make_actor_critic("mlp", SYM, (8,), (8,), weight_init="he")


def test_normalize_obs_off_feeds_raw_observations():
    env = make("probe", num_envs=TINY.num_envs)
    on = Trainer(env, TINY, "ppo")
    off = Trainer(env, dataclasses.replace(TINY, normalize_obs=False), "ppo")
    st = on.init_seeds(0, 1)
    obs = 50.0 * jax.random.normal(jax.random.PRNGKey(2), (4, 6))  # beyond the ±10 clip
    stats = st.obs_stats.replace(mean=st.obs_stats.mean + 3.0)
    raw = on.ac.actor_apply(st.params["actor"], obs)[0]
    np.testing.assert_array_equal(off.policy_fn(stats)(st.params, obs)[0], raw)
    assert float(jnp.abs(on.policy_fn(stats)(st.params, obs)[0] - raw).max()) > 1e-3


def test_recipe_diagnostics_are_logged():
    env = make("probe", num_envs=TINY.num_envs)
    tr = Trainer(env, TINY, "ppo")
    st, m = tr.runner(2)(tr.init_seeds(0, 1))
    for k in ("loss/approx_kl_last", "obs/clip_fraction", "obs/clip_fraction_max",
              "rollout/positive_reward_frac"):
        assert m[k].shape == (2,), k
    assert 0.0 <= float(m["rollout/positive_reward_frac"].min())
    assert float(m["rollout/positive_reward_frac"].max()) <= 1.0
    assert float(m["loss/approx_kl_last"][1]) > 0.0
    assert float(m["obs/clip_fraction_max"][1]) >= float(m["obs/clip_fraction"][1])


def test_clip_fractions_count_values_beyond_the_clip():
    from symmrl.normalize import clip_fractions, init_stats

    stats = init_stats(3)  # mean 0, var 1
    x = jnp.array([[0.0, 11.0, -12.0], [0.0, 1.0, 20.0], [0.0, 1.0, 2.0], [0.0, 1.0, 2.0]])
    total, worst = clip_fractions(stats, x, 10.0)
    np.testing.assert_allclose(total, 3 / 12)
    np.testing.assert_allclose(worst, 2 / 4)  # the third coordinate
    total, worst = clip_fractions(stats.replace(var=jnp.full(3, 400.0)), x, 10.0)
    assert float(total) == 0.0 and float(worst) == 0.0
