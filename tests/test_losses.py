"""PPO loss on a fixed batch against a hand computation (symmrl.ppo.losses)."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.ppo.config import PPOConfig
from symmrl.ppo.losses import (
    Batch,
    GroupArrays,
    adapt_learning_rate,
    augmented_loss,
    behavior_weight,
    mirror_inputs,
    mirror_loss,
    ppo_loss,
)
from symmrl.symmetry import MDPSymmetry, SignedPerm

LOG2PI = math.log(2 * math.pi)


def coefs_of(clip_eps=0.2, value_coef=1.0, entropy_coef=0.01, clip_value_loss=True,
             dual_clip=3.0, aug_weight_norm=False) -> PPOConfig:
    """The loss's coefficients are PPOConfig fields."""
    return PPOConfig(clip_eps=clip_eps, value_coef=value_coef, entropy_coef=entropy_coef,
                     clip_value_loss=clip_value_loss, dual_clip=dual_clip,
                     aug_weight_norm=aug_weight_norm)


def policy(p, obs):
    return obs @ p["w"], p["log_std"]


def value(p, cobs):
    return cobs @ p["v"]


PARAMS = {"w": jnp.array([[0.5]]), "log_std": jnp.zeros(1), "v": jnp.array([1.0])}


def _batch(old_mean=None):
    obs = jnp.array([[1.0], [2.0]])
    action = jnp.array([[0.5], [0.0]])
    logp = jnp.array([-0.5 * LOG2PI, -0.5 - 0.5 * LOG2PI])  # under PARAMS, hand computed
    old_logp = logp - jnp.log(jnp.array([1.5, 0.9]))  # ratios 1.5 (clipped) and 0.9
    mean = jnp.array([[0.5], [1.0]]) if old_mean is None else old_mean
    return Batch(obs=obs, critic_obs=obs, action=action, old_log_prob=old_logp,
                 old_value=jnp.array([0.5, 2.1]), old_mean=mean, old_log_std=jnp.zeros((2, 1)),
                 advantage=jnp.array([1.0, -2.0]), returns=jnp.array([2.0, 1.0]))


def test_loss_hand_computed():
    loss, aux = ppo_loss(PARAMS, _batch(), policy, value, coefs_of(0.2, 1.0, 0.01, True))
    # surrogate: max(-1*1.5, -1*1.2) = -1.2 and max(2*0.9, 2*0.9) = 1.8 -> mean 0.3
    # values V = 1, 2; clipped 0.5 + 0.2 = 0.7 and 2.1 - 0.1 = 2.0;
    # losses max(1, 1.69) = 1.69 and max(1, 1) = 1 -> mean 1.345
    entropy = 0.5 + 0.5 * LOG2PI
    np.testing.assert_allclose(aux["loss/surrogate"], 0.3, rtol=1e-6)
    np.testing.assert_allclose(aux["loss/value"], 1.345, rtol=1e-6)
    np.testing.assert_allclose(aux["loss/entropy"], entropy, rtol=1e-6)
    np.testing.assert_allclose(aux["loss/clip_fraction"], 0.5)
    np.testing.assert_allclose(aux["loss/approx_kl"], 0.0, atol=1e-7)
    np.testing.assert_allclose(loss, 0.3 + 1.345 - 0.01 * entropy, rtol=1e-6)


def test_unclipped_value_loss_and_kl():
    b = _batch(old_mean=jnp.array([[0.0], [1.0]]))
    _, aux = ppo_loss(PARAMS, b, policy, value, coefs_of(0.2, 1.0, 0.01, False))
    np.testing.assert_allclose(aux["loss/value"], 1.0, rtol=1e-6)  # (1-2)^2, (2-1)^2
    np.testing.assert_allclose(aux["loss/approx_kl"], 0.0625, rtol=1e-6)  # 0.5*0.5^2 / 2


def test_gradient_of_surrogate_only_flows_through_unclipped():
    # d surrogate / d w: sample 1 is clipped (zero grad); sample 2: -A * r * dlogp/dw / 2
    # with dlogp/dw = (a - mean) * obs = (0 - 1) * 2 = -2 -> -(-2) * 0.9 * (-2) / 2 = -1.8
    coefs = coefs_of(0.2, 0.0, 0.0, True)
    g = jax.grad(lambda p: ppo_loss(p, _batch(), policy, value, coefs)[0])(PARAMS)
    np.testing.assert_allclose(g["w"][0, 0], -1.8, rtol=1e-6)


def test_augmented_with_identity_only_is_plain():
    b = _batch()
    coefs = coefs_of()
    one = jax.tree.map(lambda x: x[None], b)
    np.testing.assert_allclose(augmented_loss(PARAMS, one, policy, value, coefs)[0],
                               ppo_loss(PARAMS, b, policy, value, coefs)[0], rtol=1e-7)


def test_mirror_inputs():
    m = SignedPerm([1, 0], [-1, -1])
    sym = MDPSymmetry(m, m, SignedPerm([0], [-1]))
    ga = GroupArrays.from_symmetry(sym)
    o, c, a = mirror_inputs(ga, jnp.array([[1.0, 2.0]]), jnp.array([[3.0, 4.0]]), jnp.array([[5.0]]))
    np.testing.assert_array_equal(o, [[[1.0, 2.0]], [[-2.0, -1.0]]])
    np.testing.assert_array_equal(c, [[[3.0, 4.0]], [[-4.0, -3.0]]])
    np.testing.assert_array_equal(a, [[[5.0]], [[-5.0]]])


def test_mirror_loss_hand_computed_with_the_target_detached():
    """rsl_rl's mirror loss: mean over samples and actions of (μ(g·s) − g·μ(s))², the
    gradient through μ(g·s) only. y → −y on a linear policy μ(s) = s W."""
    y = SignedPerm([0, 1], [1, -1])
    ga = GroupArrays.from_symmetry(MDPSymmetry(y, y, y))
    lin = lambda p, obs: (obs @ p["w"], p["log_std"])
    params = {"w": jnp.array([[1.0, 2.0], [0.0, 1.0]]), "log_std": jnp.zeros(2)}
    obs = jnp.array([[1.0, 1.0], [2.0, 0.0]])
    # s1: μ(g·s) = (1, 1), g·μ(s) = (1, −3), squared error (0, 16); s2: (2, 4) vs (2, −4),
    # (0, 64); mean over 2 samples x 2 actions: 80 / 4 = 20
    loss, grad = jax.value_and_grad(mirror_loss)(params, obs, lin, ga)
    np.testing.assert_allclose(loss, 20.0, rtol=1e-6)
    # dL/dW = 2 / (N·A) Σ (g·s)ᵀ (μ(g·s) − g·μ(s)): (1, −1)ᵀ(0, 4) + (2, 0)ᵀ(0, 8), x ½;
    # with the target's gradient too it would be [[0, 20], [0, 0]]
    np.testing.assert_allclose(grad["w"], [[0.0, 10.0], [0.0, -2.0]], rtol=1e-6)
    np.testing.assert_array_equal(grad["log_std"], 0.0)  # the std is not in it


def test_adaptive_lr():
    np.testing.assert_allclose(adapt_learning_rate(jnp.float32(1e-3), 0.02, 0.005), 1e-3 / 1.5)
    np.testing.assert_allclose(adapt_learning_rate(jnp.float32(1e-3), 0.001, 0.005), 1.5e-3)
    np.testing.assert_allclose(adapt_learning_rate(jnp.float32(1e-3), 0.005, 0.005), 1e-3)
    np.testing.assert_allclose(adapt_learning_rate(jnp.float32(1e-5), 1.0, 0.005), 1e-5)


def _one(advantage, log_ratio):
    """One sample under PARAMS (obs 1, action 0.5 = the mean) with the given log-ratio."""
    logp = -0.5 * LOG2PI
    return Batch(obs=jnp.ones((1, 1)), critic_obs=jnp.ones((1, 1)), action=jnp.full((1, 1), 0.5),
                 old_log_prob=jnp.array([logp - log_ratio]), old_value=jnp.ones(1),
                 old_mean=jnp.full((1, 1), 0.5), old_log_std=jnp.zeros((1, 1)),
                 advantage=jnp.array([advantage]), returns=jnp.ones(1))


def test_dual_clip_caps_negative_advantages():
    # A = -2, r = 5: plain clipped surrogate max(2*5, 2*1.2) = 10; dual clip 3 caps it at 6,
    # and the capped sample pushes nothing (zero gradient). A > 0 is never capped.
    b = _one(-2.0, math.log(5.0))
    plain = coefs_of(0.2, 0.0, 0.0, True, None)
    dual = coefs_of(0.2, 0.0, 0.0, True, 3.0)
    np.testing.assert_allclose(ppo_loss(PARAMS, b, policy, value, plain)[1]["loss/surrogate"],
                               10.0, rtol=1e-6)
    np.testing.assert_allclose(ppo_loss(PARAMS, b, policy, value, dual)[1]["loss/surrogate"],
                               6.0, rtol=1e-6)
    g = jax.grad(lambda p: ppo_loss(p, b, policy, value, dual)[0])(PARAMS)
    assert float(jnp.abs(g["w"]).max()) == 0.0
    # r = 2 < 3: not capped, gradient -A * r * dlogp/dw with dlogp/dw = 0 at the mean ->
    # use log_std instead: dlogp/dlog_std = z^2 - 1 = -1 -> d/dlog_std = 2 * 2 * -1 = -4
    b2 = _one(-2.0, math.log(2.0))
    g2 = jax.grad(lambda p: ppo_loss(p, b2, policy, value, dual)[0])(PARAMS)
    np.testing.assert_allclose(g2["log_std"][0], -4.0, rtol=1e-6)
    bp = _one(2.0, math.log(5.0))  # A > 0: clipped at 1.2 -> -2.4 with or without dual clip
    np.testing.assert_allclose(ppo_loss(PARAMS, bp, policy, value, dual)[1]["loss/surrogate"],
                               -2.4, rtol=1e-6)


def test_huge_ratios_give_finite_loss_and_gradient():
    """A mirrored sample far in π_old's tail: log r = 200 would overflow exp (inf) and the
    clipped branch's zero gradient times inf is NaN; log r is clamped to ±20 first."""
    for adv in (1.0, -1.0):
        for log_ratio in (200.0, -200.0):
            for dual in (None, 3.0):
                coefs = coefs_of(0.2, 1.0, 0.01, True, dual)
                b = _one(adv, log_ratio)
                loss, g = jax.value_and_grad(
                    lambda p: ppo_loss(p, b, policy, value, coefs)[0])(PARAMS)
                assert np.isfinite(float(loss)), (adv, log_ratio, dual)
                assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree.leaves(g))


def test_weighted_surrogate_hand_computed():
    # per-sample terms -1.2 and 1.8 (test_loss_hand_computed), weights 0.5 and 0.25
    b = _batch()._replace(weight=jnp.array([0.5, 0.25]))
    _, aux = ppo_loss(PARAMS, b, policy, value, coefs_of(0.2, 1.0, 0.01, True))
    np.testing.assert_allclose(aux["loss/surrogate"], (-0.6 + 0.45) / 2, rtol=1e-6)
    np.testing.assert_allclose(aux["loss/weight_mean"], 0.375, rtol=1e-6)
    np.testing.assert_allclose(aux["loss/value"], 1.345, rtol=1e-6)  # value loss unweighted


def test_behavior_weight_truncates_and_is_one_when_equal():
    g, e = jnp.array([-9.0, 0.0, 2.0]), jnp.array([0.0, 0.0, 0.0])
    np.testing.assert_allclose(behavior_weight(g, e, 1.0), [math.exp(-9.0), 1.0, 1.0],
                               rtol=1e-6)
    np.testing.assert_allclose(behavior_weight(g, e, 2.0), [math.exp(-9.0), 1.0, 2.0],
                               rtol=1e-6)
    np.testing.assert_array_equal(behavior_weight(g, e, None), [1.0, 1.0, 1.0])


def test_self_normalised_surrogate_ignores_zero_weight_copies():
    """Copy 2 has weight 0: normalised, the surrogate is copy 1's alone (the plain PPO
    surrogate), while value loss and entropy still average over both copies."""
    b = _batch()
    other = b._replace(obs=-b.obs, critic_obs=-b.critic_obs, returns=b.returns + 1.0)
    both = jax.tree.map(lambda x, y: jnp.stack([x, y]), b._replace(weight=jnp.ones(2)),
                        other._replace(weight=jnp.zeros(2)))
    norm = coefs_of(0.2, 1.0, 0.01, True, None, True)
    plain = coefs_of(0.2, 1.0, 0.01, True, None, False)
    loss_n, aux_n = augmented_loss(PARAMS, both, policy, value, norm)
    loss_p, aux_p = augmented_loss(PARAMS, both, policy, value, plain)
    surr_1 = ppo_loss(PARAMS, b, policy, value, plain)[1]["loss/surrogate"]
    np.testing.assert_allclose(aux_n["loss/surrogate"], surr_1, rtol=1e-6)  # 0.3
    np.testing.assert_allclose(aux_p["loss/surrogate"], surr_1 / 2, rtol=1e-6)  # diluted
    np.testing.assert_allclose(aux_n["loss/value"], aux_p["loss/value"], rtol=1e-7)
    np.testing.assert_allclose(loss_n - loss_p, surr_1 / 2, atol=2e-6)  # a difference of ~2
    g = jax.grad(lambda p: augmented_loss(p, both, policy, value,
                                          dataclasses.replace(norm, value_coef=0.0, entropy_coef=0.0))[0])
    g1 = jax.grad(lambda p: ppo_loss(p, b, policy, value,
                                     dataclasses.replace(plain, value_coef=0.0, entropy_coef=0.0))[0])
    np.testing.assert_allclose(g(PARAMS)["w"], g1(PARAMS)["w"], rtol=1e-6)
