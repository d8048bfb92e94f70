"""The PPO update as one pure, jitted function, and `lax.scan`s of it.

`Trainer` binds the static parts (env, networks, optimiser, symmetry arrays, config)
and exposes pure functions of the `TrainState`:

* `Trainer.init(key) -> TrainState`;
* `Trainer.update(state, key) -> (state, metrics)`: rollout of T steps over N envs, GAE,
  advantage normalisation over the whole buffer, then ``num_epochs`` × ``num_minibatches``
  gradient steps; for the ``aug`` variant every minibatch holds all its group images
  (mirrored once per update in `Trainer.group_batch`) and the loss is a ``vmap`` over
  group elements (see `symmrl.ppo.losses`); for the ``mirror`` variant each minibatch's
  loss adds ``mirror_loss_coef`` times rsl_rl's mirror loss (`losses.mirror_loss`,
  logged as ``loss/mirror``); finally the normalisers absorb the rollout's observations;
* `Trainer.runner(k, seeds)`: a jitted, buffer-donating `lax.scan` of ``k`` updates, vmapped
  over seeds when ``seeds > 1``;
* `Trainer.run_updates_upto(state, n, k_max)`: a run-time number ``n <= k_max`` of updates
  in one program (`symmrl.train` sizes its host calls with it).

Normalisation: the rollout and the update both use the statistics from before the
rollout (so the first epoch's ratio is exactly 1); the statistics are then updated with
the rollout's observations and act from the next rollout on.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import optax

from symmrl.metrics import EPISODE_END, curriculum_metrics
from symmrl.nets import make_actor_critic
from symmrl.normalize import clip_fractions, init_stats, normalize, update_stats
from symmrl.ppo.config import PPOConfig, VariantSpec, variant_spec
from symmrl.ppo.gae import gae, normalize_advantages
from symmrl.ppo.losses import (
    Batch,
    GroupArrays,
    act_on,
    adapt_learning_rate,
    augmented_loss,
    behavior_weight,
    mirror_inputs,
    mirror_loss,
    old_outputs,
)
from symmrl.ppo.policy_io import actor_policy
from symmrl.ppo.rollout import Transition, episode_stats, rollout
from symmrl.ppo.state import TrainState

_SHARED = ("advantage", "returns")
"""`Batch` fields without a group axis: invariant, shared by every mirror image."""


class Trainer:
    """PPO for one env, variant and config (static); its methods are pure in the state.

    Args:
      env: a `VecEnv` from `symmrl.envs.make(name, num_envs=cfg.num_envs)`.
      cfg: the PPO hyperparameters.
      variant: ``"ppo"``, ``"aug"``, ``"eqic"`` or ``"mirror"`` (see
        `symmrl.ppo.config.VARIANTS`), or a `VariantSpec` directly (e.g. equivariant nets
        *and* augmentation, for tests).
    """

    def __init__(self, env: Any, cfg: PPOConfig, variant: str | VariantSpec):
        if getattr(env, "num_envs", cfg.num_envs) != cfg.num_envs:
            raise ValueError(f"env has {env.num_envs} envs, config says {cfg.num_envs}")
        self.env, self.cfg, self.variant = env, cfg, variant
        self.spec = variant if isinstance(variant, VariantSpec) else variant_spec(variant)
        self.symmetry = env.symmetry
        self.ac = make_actor_critic(
            self.spec.nets, self.symmetry, cfg.actor_hidden, cfg.critic_hidden,
            cfg.activation, cfg.init_std, std_param=cfg.std_param,
            weight_init=cfg.weight_init, actor_out_scale=cfg.actor_out_scale,
            adaptation_hidden=cfg.adaptation_hidden,
        )
        self.group = GroupArrays.from_symmetry(self.symmetry)
        self.tx = optax.chain(
            optax.clip_by_global_norm(cfg.max_grad_global_norm),
            optax.scale_by_adam(eps=cfg.adam_eps),
        )

    # ------------------------------------------------------------------ networks

    def _normalize(self, stats, x):
        if not self.cfg.normalize_obs:
            return x
        return normalize(stats, x, self.cfg.obs_clip)

    def policy_fn(self, obs_stats):
        """``(params, obs) -> (mean, log_std)`` with the actor's normaliser applied (the
        saved policy's, `policy_io.actor_policy`)."""
        return actor_policy(self.ac.actor_apply, obs_stats, self.cfg.obs_clip,
                            self.cfg.normalize_obs)

    def value_fn(self, critic_stats):
        """``(params, critic_obs) -> value`` with the critic's normaliser applied."""

        def value(params, critic_obs):
            return self.ac.critic_apply(params["critic"],
                                        self._normalize(critic_stats, critic_obs))
        return value

    # ------------------------------------------------------------------ init

    def init(self, key: jax.Array) -> TrainState:
        """A fresh train state (networks, optimiser, normalisers, env reset)."""
        k_net, k_env, k_run, k_start = jax.random.split(key, 4)
        params = self.ac.init(k_net)
        env_state = self.env.reset(k_env)
        if self.cfg.random_episode_start:
            # as the reference: the first episodes start part-way, desynchronising truncations
            env_state = self.env.spread_episode_starts(env_state, k_start)
        return TrainState(
            params=params,
            opt_state=self.tx.init(params),
            obs_stats=init_stats(self.symmetry.obs.size),
            critic_stats=init_stats(self.symmetry.critic_obs.size),
            env_state=env_state,
            key=k_run,
            learning_rate=jnp.asarray(self.cfg.learning_rate, jnp.float32),
            update=jnp.zeros((), jnp.int32),
        )

    def init_seeds(self, seed: int, seeds: int) -> TrainState:
        """``seeds`` independent states for seeds ``seed, seed + 1, ...`` (stacked if > 1)."""
        if seeds == 1:
            return self._jitted_init[0](jax.random.PRNGKey(seed))
        keys = jnp.stack([jax.random.PRNGKey(seed + i) for i in range(seeds)])
        return self._jitted_init[1](keys)

    @functools.cached_property
    def _jitted_init(self):
        """``(jit(init), jit(vmap(init)))``, made once: each call of `init_seeds` (a run
        and its resume in one process) reuses the compiled program."""
        return jax.jit(self.init), jax.jit(jax.vmap(self.init))

    # ------------------------------------------------------------------ update

    def group_batch(self, params, policy, value, flat: Batch) -> Batch:
        """The update's samples with a leading group axis on inputs and old outputs.

        ``obs, critic_obs, action`` and ``old_*`` become ``[|G'|, N, ...]``; advantages
        and returns stay ``[N]`` (invariant, shared by all images). Without augmentation
        ``|G'| = 1``. With it, ``|G'| = |G|``: element g holds the mirrored inputs g·s, g·a
        (computed here once per update, not per minibatch and epoch) and the rollout
        parameters' outputs there, π_old(g·a | g·s) and V_old(g·s); element 0 (the
        identity) keeps the rollout's own numbers. Copying the identity's values instead
        (as the reference does) would be exact only for an already equivariant policy
        (tied std included) and invariant critic. ``weight`` is 1 for the identity and the
        truncated behaviour correction π_old(g·a|g·s) / π_old(a|s) for g
        (`PPOConfig.aug_weight_max`, `losses.behavior_weight`); without augmentation it
        stays None (no weighting).

        ``aug_mode="reference"`` builds the mirrored copies as the reference's
        ``ppo_augment.py`` stores them: old log-prob and value copied from the original
        sample, old mean mirrored (ρ_A μ) and old std permuted (|ρ_A| σ), weight 1.
        """
        if not self.spec.augment:  # one image; no weights (all 1)
            return Batch(*(x if x is None or name in _SHARED else x[None]
                           for name, x in zip(Batch._fields, flat, strict=True)))
        # only g ≠ e is evaluated: element 0 of the group is the identity (GroupArrays)
        others = jax.tree.map(lambda x: x[1:], self.group)
        obs_g, cobs_g, act_g = mirror_inputs(others, flat.obs, flat.critic_obs, flat.action)
        first = lambda x, g: jnp.concatenate([x[None], g])
        if self.cfg.aug_mode == "reference":
            n_g = others.order
            copy = lambda x: jnp.broadcast_to(x, (n_g, *x.shape))
            mean = jax.vmap(lambda p, sg: act_on(flat.old_mean, p, sg))(
                others.action_perm, others.action_sign)
            log_std = jax.vmap(lambda p: act_on(flat.old_log_std, p, jnp.ones_like(
                flat.old_log_std[0])))(others.action_perm)
            return flat._replace(
                obs=first(flat.obs, obs_g), critic_obs=first(flat.critic_obs, cobs_g),
                action=first(flat.action, act_g),
                weight=jnp.ones((n_g + 1, *flat.advantage.shape), flat.advantage.dtype),
                old_mean=first(flat.old_mean, mean),
                old_log_std=first(flat.old_log_std, log_std),
                old_log_prob=first(flat.old_log_prob, copy(flat.old_log_prob)),
                old_value=first(flat.old_value, copy(flat.old_value)),
            )
        mean, log_std, logp, v = jax.vmap(
            lambda o, c, a: old_outputs(params, policy, value, o, c, a))(obs_g, cobs_g, act_g)
        w = behavior_weight(logp, flat.old_log_prob[None], self.cfg.aug_weight_max)
        return flat._replace(
            obs=first(flat.obs, obs_g), critic_obs=first(flat.critic_obs, cobs_g),
            action=first(flat.action, act_g), weight=first(jnp.ones_like(flat.advantage), w),
            old_mean=first(flat.old_mean, mean), old_log_std=first(flat.old_log_std, log_std),
            old_log_prob=first(flat.old_log_prob, logp), old_value=first(flat.old_value, v),
        )

    def minibatch_loss(self, params, policy, value, mb: Batch):
        """The loss of one minibatch of `group_batch` layout, averaged over its images;
        with the mirror loss on (`VariantSpec.mirror_loss`) plus ``mirror_loss_coef``
        times `losses.mirror_loss` at the collected observations (image 0), as rsl_rl
        adds it to each minibatch's loss (aux ``loss/mirror``)."""
        n_g = mb.obs.shape[0]
        share = lambda x: jnp.broadcast_to(x, (n_g, *x.shape))
        batches = mb._replace(advantage=share(mb.advantage), returns=share(mb.returns))
        loss, aux = augmented_loss(params, batches, policy, value, self.cfg)
        if self.spec.mirror_loss:
            mirror = mirror_loss(params, mb.obs[0], policy, self.group)
            loss = loss + self.cfg.mirror_loss_coef * mirror
            aux = {**aux, "loss/mirror": mirror}
        return loss, aux

    def minibatches(self, groups: Batch, perm: jax.Array) -> Batch:
        """``groups`` shuffled by ``perm [N]`` and split: leaves ``[M, ...]`` (one gather
        per leaf; each SGD step then reads a contiguous slice)."""
        m = self.cfg.num_minibatches
        idx = perm.reshape(m, -1)
        per_sample = lambda x: x[idx]
        per_group = lambda x: jnp.moveaxis(x[:, idx], 1, 0)
        return Batch(*(x if x is None else per_sample(x) if name in _SHARED else per_group(x)
                       for name, x in zip(Batch._fields, groups, strict=True)))

    def _flatten(self, tr: Transition, adv, ret) -> Batch:
        n = self.cfg.batch_size
        f = lambda x: x.reshape((n, *x.shape[2:]))
        return Batch(obs=f(tr.obs), critic_obs=f(tr.critic_obs), action=f(tr.action),
                     old_log_prob=f(tr.log_prob), old_value=f(tr.value), old_mean=f(tr.mean),
                     old_log_std=f(tr.log_std), advantage=f(adv), returns=f(ret))

    def _sgd_step(self, policy, value, carry, mb: Batch):
        params, opt_state, lr = carry
        (_, aux), grads = jax.value_and_grad(self.minibatch_loss, has_aux=True)(
            params, policy, value, mb)
        if self.cfg.lr_schedule == "adaptive":
            lr = adapt_learning_rate(lr, aux["loss/approx_kl"], self.cfg.desired_kl)
        updates, opt_state = self.tx.update(grads, opt_state, params)
        params = optax.apply_updates(params, jax.tree.map(lambda u: -lr * u, updates))
        aux = {**aux, "opt/grad_norm": optax.tree.norm(grads)}
        return (params, opt_state, lr), aux

    def update(self, state: TrainState, key: jax.Array) -> tuple[TrainState, dict]:
        """One PPO update (pure). Returns the new state and scalar metrics."""
        cfg = self.cfg
        k_roll, k_perm = jax.random.split(key)
        policy, value = self.policy_fn(state.obs_stats), self.value_fn(state.critic_stats)
        env_state, tr = rollout(self.env, policy, value, state.params, state.env_state,
                                k_roll, cfg.num_steps)
        adv, ret = gae(tr.reward, tr.value, tr.next_value, tr.terminated, tr.truncated,
                       cfg.gamma, cfg.gae_lambda)
        flat = self._flatten(tr, normalize_advantages(adv), ret)
        groups = self.group_batch(state.params, policy, value, flat)

        n, e = cfg.batch_size, cfg.num_epochs
        step = functools.partial(self._sgd_step, policy, value)
        sgd = lambda c, mbs: jax.lax.scan(step, c, mbs)
        carry = (state.params, state.opt_state, state.learning_rate)
        if cfg.permutation == "update":  # one shuffle shared by all epochs (reference)
            mbs = self.minibatches(groups, jax.random.permutation(k_perm, n))
            carry, aux = jax.lax.scan(lambda c, _: sgd(c, mbs), carry, None, length=e)
        else:  # a fresh shuffle per epoch
            perms = jax.vmap(lambda k: jax.random.permutation(k, n))(
                jax.random.split(k_perm, e))
            carry, aux = jax.lax.scan(lambda c, p: sgd(c, self.minibatches(groups, p)),
                                      carry, perms)
        params, opt_state, lr = carry

        n_obs = tr.obs.reshape(n, -1)
        n_cobs = tr.critic_obs.reshape(n, -1)
        new = state.replace(
            params=params, opt_state=opt_state, learning_rate=lr, env_state=env_state,
            obs_stats=update_stats(state.obs_stats, n_obs, self.symmetry.obs),
            critic_stats=update_stats(state.critic_stats, n_cobs, self.symmetry.critic_obs),
            update=state.update + 1,
        )
        metrics = {k: v.mean() for k, v in aux.items()}
        metrics["loss/approx_kl_last"] = aux["loss/approx_kl"].reshape(-1)[-1]
        if self.spec.augment:  # the mean behaviour weight of the mirrored samples
            metrics["aug/mirror_weight"] = groups.weight[1:].mean()
        if cfg.normalize_obs:  # how often the normaliser's clip bites (all; worst coordinate)
            metrics["obs/clip_fraction"], metrics["obs/clip_fraction_max"] = clip_fractions(
                state.obs_stats, n_obs, cfg.obs_clip)
        metrics.update(episode_stats(tr))
        metrics.update({f"env/{k}": v.mean() for k, v in tr.metrics.items()
                        if not k.startswith(EPISODE_END)})
        metrics.update(curriculum_metrics(env_state))
        metrics.update({
            "rollout/reward": tr.reward.mean(),
            "rollout/positive_reward_frac": jnp.mean(tr.reward > 0),
            "rollout/value": tr.value.mean(),
            "rollout/advantage_raw_std": adv.std(),
            "opt/learning_rate": lr,
            "policy/std": jnp.exp(tr.log_std).mean(),
        })
        return new, metrics

    # ------------------------------------------------------------------ scan

    def run_updates(self, state: TrainState, k: int) -> tuple[TrainState, dict]:
        """``k`` updates in a `lax.scan`; the state's key drives them. Metrics ``[k]``."""

        def body(s, _):
            key, sub = jax.random.split(s.key)
            return self.update(s.replace(key=key), sub)

        return jax.lax.scan(body, state, None, length=k)

    def run_updates_upto(self, state: TrainState, n: jax.Array, k_max: int
                         ) -> tuple[TrainState, dict]:
        """``n`` updates (a traced int in ``1..k_max``) in one `lax.fori_loop`, so one
        compiled program serves every count. Metrics ``[k_max]``; rows ``>= n`` are NaN.
        Each update is the same computation as in `run_updates`."""
        update = jax.jit(self.update)  # traced once: eval_shape's trace is reused in body
        key, sub = jax.random.split(state.key)
        shapes = jax.eval_shape(update, state.replace(key=key), sub)[1]
        buf = jax.tree.map(lambda m: jnp.full((k_max, *m.shape), jnp.nan, m.dtype), shapes)

        def body(i, carry):
            s, buf = carry
            key, sub = jax.random.split(s.key)
            s, m = update(s.replace(key=key), sub)
            return s, jax.tree.map(lambda b, x: b.at[i].set(x), buf, m)

        return jax.lax.fori_loop(0, jnp.minimum(n, k_max), body, (state, buf))

    def runner(self, k: int, seeds: int = 1):
        """A jitted ``state -> (state, metrics)`` of ``k`` updates; donates the state.

        With ``seeds > 1`` it is vmapped over the leading seed axis (metrics ``[S, k]``).
        """
        fn = functools.partial(self.run_updates, k=k)
        if seeds > 1:
            fn = jax.vmap(fn)
        return jax.jit(fn, donate_argnums=0)
