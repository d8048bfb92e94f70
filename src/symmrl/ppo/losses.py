"""The PPO loss on one minibatch, its mirror-augmented form, and the adaptive-KL rule.

Pure functions of parameters and a `Batch`; the networks enter as two callables
``policy(params, obs) -> (mean, log_std)`` and ``value(params, critic_obs) -> value``
(observation normalisation included), so the losses never know which variant they train.

Augmentation (variant ``aug``): a minibatch holds one copy per group element, ``g·s``,
``g·a`` (`mirror_inputs`, applied once per update), and the loss is the mean over the copies
(`augmented_loss`, a ``vmap`` over the group axis). Advantages and returns are invariant
and shared by all copies. The old log-probs and values of the mirrored copies are those
of the *rollout* policy at the mirrored samples, π_old(g·a | g·s) and V_old(g·s)
(computed once per update, see `symmrl.ppo.train`). The reference (rsl_rl's
``ppo_augment``) copies the original log-prob and value instead, which is only right if
the old policy is already equivariant and the old critic invariant.

Mirror loss (variant ``mirror``, rsl_rl's symmetry extension): `mirror_loss`, a soft
equivariance penalty on the action means, added to each minibatch's PPO loss.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from symmrl.nets import distribution
from symmrl.ppo.config import PPOConfig

Policy = Callable[[Any, jax.Array], tuple[jax.Array, jax.Array]]
Value = Callable[[Any, jax.Array], jax.Array]


class Batch(NamedTuple):
    """A minibatch of transitions; every leaf has a leading sample axis ``[N]``.

    Attributes:
      obs: ``[N, O]`` raw actor observations.
      critic_obs: ``[N, C]`` raw critic observations.
      action: ``[N, A]`` actions taken.
      old_log_prob: ``[N]`` log π_old(action | obs).
      old_value: ``[N]`` V_old(critic_obs).
      old_mean: ``[N, A]`` mean of π_old at obs (for the KL).
      old_log_std: ``[N, A]`` log std of π_old (broadcast).
      advantage: ``[N]`` normalised advantages.
      returns: ``[N]`` value targets.
      weight: ``[N]`` weight of each sample's surrogate term, or None (all 1). For a
        mirrored copy of ``aug`` it is the behaviour correction π_old(g·a|g·s) /
        π_old(a|s), truncated (`behavior_weight`).
    """

    obs: jax.Array
    critic_obs: jax.Array
    action: jax.Array
    old_log_prob: jax.Array
    old_value: jax.Array
    old_mean: jax.Array
    old_log_std: jax.Array
    advantage: jax.Array
    returns: jax.Array
    weight: jax.Array | None = None


LOG_RATIO_MAX = 20.0
"""|log π/π_old| is clamped to this before ``exp`` (its gradient is zero beyond)."""


def gaussian_kl(mean0, log_std0, mean1, log_std1) -> jax.Array:
    """KL(N0 ‖ N1) of diagonal Gaussians, summed over the last axis: ``[...]``."""
    var0, var1 = jnp.exp(2 * log_std0), jnp.exp(2 * log_std1)
    return jnp.sum(log_std1 - log_std0 + (var0 + (mean0 - mean1) ** 2) / (2 * var1) - 0.5, -1)


def ppo_loss(
    params: Any, batch: Batch, policy: Policy, value: Value, coefs: PPOConfig
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Clipped-surrogate PPO loss (rsl_rl form) on one minibatch; ``coefs`` supplies
    clip_eps, value_coef, entropy_coef, clip_value_loss and dual_clip.

    ``loss = surrogate + value_coef * value_loss - entropy_coef * entropy`` with
      surrogate = mean(max(-A·r, -A·clip(r, 1 ± ε))), r = exp(log π − log π_old), and
        with ``dual_clip = c`` each term of a sample with A < 0 capped at c·|A| (dual-clip
        PPO, Ye et al. 2020; ``None``: off, as the reference). log r is clamped to ±20
        first (`LOG_RATIO_MAX`): a mirrored sample of ``aug`` far in the tail of
        π_old(·|g·s) can have log r > 88, where exp overflows and the clipped branch's
        zero gradient times inf is NaN (that is how an aug run on the GPU died);
      value_loss = mean(max((V − R)², (V_old + clip(V − V_old, ±ε) − R)²)) (clipped), or
        mean((V − R)²) when ``clip_value_loss`` is off; no ½ factor, as the reference;
      entropy = mean over samples of the Gaussian entropy (summed over actions).

    Returns:
      ``(loss, aux)`` with aux scalars: surrogate, value_loss, entropy, approx_kl (the
      exact Gaussian KL(π_old ‖ π) averaged over samples) and clip_fraction.
    """
    mean, log_std = policy(params, batch.obs)
    log_p = distribution.log_prob(mean, log_std, batch.action)
    ratio = jnp.exp(jnp.clip(log_p - batch.old_log_prob, -LOG_RATIO_MAX, LOG_RATIO_MAX))
    adv = batch.advantage
    clipped = jnp.clip(ratio, 1.0 - coefs.clip_eps, 1.0 + coefs.clip_eps)
    per_sample = jnp.maximum(-adv * ratio, -adv * clipped)
    if coefs.dual_clip is not None:
        per_sample = jnp.where(adv < 0, jnp.minimum(per_sample, -coefs.dual_clip * adv),
                               per_sample)
    if batch.weight is not None:
        per_sample = per_sample * jax.lax.stop_gradient(batch.weight)
    surrogate = jnp.mean(per_sample)

    v = value(params, batch.critic_obs)
    if coefs.clip_value_loss:
        v_clip = batch.old_value + jnp.clip(v - batch.old_value, -coefs.clip_eps, coefs.clip_eps)
        value_loss = jnp.mean(jnp.maximum((v - batch.returns) ** 2, (v_clip - batch.returns) ** 2))
    else:
        value_loss = jnp.mean((v - batch.returns) ** 2)

    ent = jnp.mean(jnp.broadcast_to(distribution.entropy(log_std), log_p.shape))
    loss = surrogate + coefs.value_coef * value_loss - coefs.entropy_coef * ent
    log_std_b = jnp.broadcast_to(log_std, mean.shape)
    kl = jnp.mean(gaussian_kl(batch.old_mean, batch.old_log_std, mean, log_std_b))
    aux = {
        "loss/surrogate": surrogate,
        "loss/weight_mean": (jnp.ones(()) if batch.weight is None
                             else jnp.mean(batch.weight).astype(surrogate.dtype)),
        "loss/value": value_loss,
        "loss/entropy": ent,
        "loss/approx_kl": jax.lax.stop_gradient(kl),
        "loss/clip_fraction": jnp.mean((jnp.abs(ratio - 1.0) > coefs.clip_eps).astype(ratio.dtype)),
    }
    if coefs.dual_clip is not None:  # samples whose term the cap replaced
        aux["loss/dual_clip_fraction"] = jnp.mean(
            ((adv < 0) & (ratio > coefs.dual_clip)).astype(ratio.dtype))
    return loss, aux


def augmented_loss(
    params: Any, batches: Batch, policy: Policy, value: Value, coefs: PPOConfig
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """The PPO loss averaged over group copies: ``batches`` leaves are ``[|G|, N, ...]``.

    With one copy (``|G| = 1``, the identity) and no weights this is exactly `ppo_loss`.
    With ``coefs.aug_weight_norm`` and weighted copies (``batches.weight``, set by
    augmentation) the surrogate is self-normalised over all copies,
    Σ w·term / Σ w instead of Σ w·term / (|G|·N): samples the weights discount then no
    longer shrink the policy gradient next to the entropy bonus and value loss.
    """
    losses, aux = jax.vmap(lambda b: ppo_loss(params, b, policy, value, coefs))(batches)
    aux = jax.tree.map(jnp.mean, aux)
    loss = losses.mean()
    if coefs.aug_weight_norm and batches.weight is not None:
        surrogate = aux["loss/surrogate"] / aux["loss/weight_mean"]
        loss = loss + surrogate - aux["loss/surrogate"]
        aux = {**aux, "loss/surrogate": surrogate}
    return loss, aux


class GroupArrays(NamedTuple):
    """``[|G|, n]`` gather indices and signs of the obs, critic-obs and action reps."""

    obs_perm: jax.Array
    obs_sign: jax.Array
    critic_perm: jax.Array
    critic_sign: jax.Array
    action_perm: jax.Array
    action_sign: jax.Array

    @classmethod
    def from_symmetry(cls, symmetry: Any) -> GroupArrays:
        """From an `MDPSymmetry` (any finite group; element 0 is the identity)."""
        reps = (symmetry.obs, symmetry.critic_obs, symmetry.action)
        arrs = []
        for rep in reps:
            arrs += [jnp.asarray(rep.perms(), jnp.int32), jnp.asarray(rep.signs(), jnp.float32)]
        return cls(*arrs)

    @property
    def order(self) -> int:
        return self.obs_perm.shape[0]


def act_on(x: jax.Array, perm: jax.Array, sign: jax.Array) -> jax.Array:
    """``(g·x)[..., i] = sign[i] * x[..., perm[i]]`` for one element's ``[n]`` arrays."""
    return jnp.take(x, perm, axis=-1) * sign.astype(x.dtype)


def mirror_inputs(ga: GroupArrays, obs, critic_obs, action):
    """All group images of (obs, critic_obs, action): leaves ``[|G|, ...]``."""

    def one(op, os_, cp, cs, ap, as_):
        return act_on(obs, op, os_), act_on(critic_obs, cp, cs), act_on(action, ap, as_)

    return jax.vmap(one)(*ga)


def mirror_loss(params: Any, obs: jax.Array, policy: Policy, ga: GroupArrays) -> jax.Array:
    """rsl_rl's mirror loss on the action means: mean((μ(g·s) − sg[g·μ(s)])²), a scalar.

    As rsl_rl's ``Symmetry.compute_loss`` (``rsl_rl/extensions/symmetry.py``): the policy
    mean at each mirrored observation g·s is pulled towards the mirror of its mean at s,
    whose gradient is stopped (the target is detached); the mean is over the elements
    g ≠ e, the samples and the action dimensions (``nn.functional.mse_loss``); the std
    and the critic are not in it. It is 0 exactly when μ is equivariant on ``obs``.

    Args:
      params: the train state's parameters (``policy`` reads ``params["actor"]``).
      obs: ``[N, O]`` raw actor observations (``policy`` normalises them).
      policy: ``(params, obs) -> (mean, log_std)``.
      ga: the group's arrays (`GroupArrays.from_symmetry`; element 0 is the identity).
    """
    mean, _ = policy(params, obs)
    target = jax.lax.stop_gradient(mean)
    others = jax.tree.map(lambda x: x[1:], ga)

    def one(op, os_, ap, as_):
        pred, _ = policy(params, act_on(obs, op, os_))
        return jnp.mean((pred - act_on(target, ap, as_)) ** 2)

    return jnp.mean(jax.vmap(one)(others.obs_perm, others.obs_sign, others.action_perm,
                                  others.action_sign))


def old_outputs(
    params: Any, policy: Policy, value: Value, obs, critic_obs, action
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """π_old and V_old at given samples: ``(mean [N, A], log_std [N, A], log_prob [N], value [N])``."""
    mean, log_std = policy(params, obs)
    log_std = jnp.broadcast_to(log_std, mean.shape)
    return mean, log_std, distribution.log_prob(mean, log_std, action), value(params, critic_obs)


def behavior_weight(old_log_prob_g: jax.Array, old_log_prob_e: jax.Array,
                    max_weight: float | None) -> jax.Array:
    """The importance weight of a mirrored sample (g·s, g·a), ``[N]``.

    The sample was drawn as a ~ π_old(·|s), then mirrored, so its behaviour density at g·s
    is π_old(a|s), while PPO's ratio is taken against the proximal policy π_old(·|g·s).
    Decoupled PPO (Hilton et al. 2021) weights such a term by π_old(g·a|g·s) / π_old(a|s),
    here truncated at ``max_weight`` (``None``: weight 1, the proximal ratio alone). It is
    exactly 1 for an equivariant old policy with tied std.
    """
    if max_weight is None:
        return jnp.ones_like(old_log_prob_g)
    log_w = old_log_prob_g - old_log_prob_e
    return jnp.exp(jnp.minimum(log_w, jnp.log(max_weight)))


def adapt_learning_rate(lr: jax.Array, kl: jax.Array, desired_kl: float) -> jax.Array:
    """rsl_rl's adaptive rule: lr / 1.5 (floor 1e-5) if kl > 2·target, x1.5 (cap 1e-2) if < ½·target."""
    lr = jnp.where(kl > 2.0 * desired_kl, jnp.maximum(1e-5, lr / 1.5), lr)
    return jnp.where((kl < 0.5 * desired_kl) & (kl > 0.0), jnp.minimum(1e-2, lr * 1.5), lr)
