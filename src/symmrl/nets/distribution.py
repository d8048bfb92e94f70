"""The diagonal Gaussian used by the policies: pure jnp functions, no state.

Shapes: ``mean``/``action`` are ``[..., A]``; ``log_std`` is ``[A]`` (state-independent)
or broadcastable to ``mean``. Log-probabilities and entropies sum over the action axis.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

__all__ = ["entropy", "log_prob", "sample"]

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def sample(key: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Draws ``a ~ N(mean, exp(log_std)²)``; returns ``[..., A]`` like ``mean``."""
    noise = jax.random.normal(key, mean.shape, mean.dtype)
    return mean + jnp.exp(log_std) * noise


def log_prob(mean: jax.Array, log_std: jax.Array, action: jax.Array) -> jax.Array:
    """``log N(action; mean, exp(log_std)²)`` summed over the last axis: ``[...]``."""
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - _HALF_LOG_2PI, axis=-1)


def entropy(log_std: jax.Array) -> jax.Array:
    """Entropy of the state-independent Gaussian, summed over actions: ``[]`` for ``[A]``."""
    return jnp.sum(log_std + 0.5 + _HALF_LOG_2PI, axis=-1)
