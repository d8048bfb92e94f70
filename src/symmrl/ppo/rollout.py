"""Collecting a rollout: ``num_steps`` env steps of the current policy in a `lax.scan`.

The record of each step is a `Transition` with ``[T, B, ...]`` leaves. Besides the
sampled action, its log-prob and V(s), it stores V of the observation that follows the
step in the same episode, ``V(info["final_critic_obs"])``, so GAE can bootstrap
truncated episodes correctly (see `symmrl.ppo.gae`).

Only the actor runs inside the scan (it chooses the actions). The critic does not
influence the trajectory, so both of its inputs, ``critic_obs`` and
``final_critic_obs`` of every step, are collected and valued after the scan in one
call on ``[2T, B]`` rows instead of 2T calls on ``[B]``: the same FLOPs in larger
matmuls.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from symmrl.metrics import EPISODE_END
from symmrl.nets import distribution


class Transition(NamedTuple):
    """One rollout, leaves ``[T, B, ...]``.

    Attributes:
      obs, critic_obs: ``[T, B, O]``, ``[T, B, C]`` raw observations at s_t.
      action: ``[T, B, A]`` sampled action (unclipped; the env clips).
      log_prob: ``[T, B]`` log π(a_t | s_t) under the rollout parameters.
      mean: ``[T, B, A]`` policy mean at s_t.
      log_std: ``[T, B, A]`` policy log std (broadcast).
      value: ``[T, B]`` V(s_t).
      next_value: ``[T, B]`` V(final critic obs of step t) = V(s_{t+1}) inside an episode.
      reward, terminated, truncated: ``[T, B]``.
      episode_return, episode_length: ``[T, B]``; valid where the episode ended at t.
      metrics: the env's per-step metrics, each ``[T, B]``.
    """

    obs: jax.Array
    critic_obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    mean: jax.Array
    log_std: jax.Array
    value: jax.Array
    next_value: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    episode_return: jax.Array
    episode_length: jax.Array
    metrics: dict[str, jax.Array]


def rollout(
    env: Any,
    policy: Callable[[Any, jax.Array], tuple[jax.Array, jax.Array]],
    value: Callable[[Any, jax.Array], jax.Array],
    params: Any,
    env_state: Any,
    key: jax.Array,
    num_steps: int,
    deterministic: bool = False,
) -> tuple[Any, Transition]:
    """Runs ``num_steps`` batched env steps.

    Args:
      env: a `VecEnv` (leaves ``[B, ...]``).
      policy: ``(params, obs[B, O]) -> (mean[B, A], log_std[A])`` (normalisation inside).
      value: ``(params, critic_obs[..., C]) -> [...]`` (called once, on ``[2T, B, C]``).
      params: network variables.
      env_state: the batched env state.
      key: PRNG key.
      num_steps: T.
      deterministic: act with the mean (evaluation).

    Returns:
      ``(env_state, transitions)``.
    """

    def step(s, k):
        mean, log_std = policy(params, s.obs)
        log_std = jnp.broadcast_to(log_std, mean.shape)
        action = mean if deterministic else distribution.sample(k, mean, log_std)
        log_p = distribution.log_prob(mean, log_std, action)
        nxt = env.step(s, action)
        tr = Transition(
            obs=s.obs, critic_obs=s.critic_obs, action=action, log_prob=log_p, mean=mean,
            log_std=log_std, value=(), next_value=(), reward=nxt.reward,
            terminated=nxt.terminated, truncated=nxt.truncated,
            episode_return=nxt.info["episode_return"],
            episode_length=nxt.info["episode_length"].astype(jnp.float32),
            metrics=dict(nxt.metrics),
        )
        return nxt, (tr, nxt.info["final_critic_obs"])

    env_state, (tr, final_cobs) = jax.lax.scan(step, env_state,
                                               jax.random.split(key, num_steps))
    v = value(params, jnp.concatenate([tr.critic_obs, final_cobs]))
    return env_state, tr._replace(value=v[:num_steps], next_value=v[num_steps:])


def episode_stats(tr: Transition) -> dict[str, jax.Array]:
    """Mean return and length of the episodes that ended in a rollout (NaN if none), and
    the mean of each ``end/<name>`` env metric at those episodes' last steps, as
    ``episode/<name>``."""
    done = jnp.maximum(tr.terminated, tr.truncated)
    n = done.sum()
    safe = jnp.maximum(n, 1.0)
    nan = jnp.float32(jnp.nan)

    def per_episode(x):
        return jnp.where(n > 0, (x * done).sum() / safe, nan)

    out = {
        "episode/return": per_episode(tr.episode_return),
        "episode/length": per_episode(tr.episode_length),
        "episode/count": n,
        "episode/terminated_frac": per_episode(tr.terminated),
    }
    out.update({f"episode/{k.removeprefix(EPISODE_END)}": per_episode(v)
                for k, v in tr.metrics.items() if k.startswith(EPISODE_END)})
    return out
