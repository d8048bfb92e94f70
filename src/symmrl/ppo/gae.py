"""Generalised advantage estimation with separate termination and truncation.

A time limit is not a termination: where an episode was truncated, the target still
bootstraps from the value of the episode's last observation, ``V(final_critic_obs)``;
only a termination zeroes the bootstrap. Either kind of episode end stops the
recursion of advantages across the reset.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminated: jax.Array,
    truncated: jax.Array,
    gamma: float,
    lam: float,
) -> tuple[jax.Array, jax.Array]:
    """Advantages and value targets of one rollout.

    Args:
      rewards: ``[T, B]`` reward of transition t.
      values: ``[T, B]`` V(s_t).
      next_values: ``[T, B]`` V of the observation that follows s_t in the same episode:
        V(s_{t+1}) inside an episode, V(final obs) where the episode ended at t (its value
        is ignored where ``terminated``). With the VecEnv's ``info["final_critic_obs"]``
        this is simply ``V(final_critic_obs_t)`` at every t.
      terminated: ``[T, B]`` 1.0 where the MDP ended at t (no bootstrap).
      truncated: ``[T, B]`` 1.0 where the time limit cut the episode at t (bootstrap).
      gamma: discount.
      lam: GAE lambda.

    Returns:
      ``(advantages, returns)``, both ``[T, B]``; ``returns = advantages + values``.
    """
    terminated = terminated.astype(values.dtype)
    done = jnp.maximum(terminated, truncated.astype(values.dtype))
    deltas = rewards + gamma * (1.0 - terminated) * next_values - values
    decay = gamma * lam * (1.0 - done)

    def step(carry, x):
        delta, d = x
        adv = delta + d * carry
        return adv, adv

    _, adv = jax.lax.scan(step, jnp.zeros_like(values[0]), (deltas, decay), reverse=True)
    return adv, adv + values


def normalize_advantages(adv: jax.Array, eps: float = 1e-8) -> jax.Array:
    """Zero mean, unit std over the whole buffer, ``[T, B]`` -> same.

    As the reference (rsl_rl, torch's default unbiased std, ``ddof=1``).
    """
    return (adv - adv.mean()) / (adv.std(ddof=1) + eps)
