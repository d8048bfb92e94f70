"""Running observation normalisation, optionally exactly symmetric under the mirror.

Why symmetric statistics matter: an equivariant policy sees ``normalize(obs)``, so it
stays equivariant in the raw observation only if normalize(ρx) = ρ normalize(x). With
statistics estimated from asymmetric data (a robot that happened to turn left more),
a plain per-coordinate normaliser breaks that: the mean of a lateral velocity drifts off
zero and mirrored joints get different scales, so the "exact" net is no longer exact.

With ``rep`` given, `update_stats` uses the moments of the group-augmented batch
{ρ(g)x : g ∈ G, x ∈ batch} (as if every sample had also been seen mirrored). Then

* the mean is the group average of ρ(g)·mean, i.e. it lies in the invariant subspace
  (e.g. exactly 0 on sign-flipped coordinates, equal on swapped ones);
* the variance is the average over each orbit of the coordinates (constant on orbits).

The result is written through the orbit tying of invariant vectors, so it is symmetric to
the bit, not only up to rounding; the parallel (Chan/Welford) merge is elementwise and
sign-symmetric, so the running statistics stay exactly symmetric across updates, and
normalize(ρx) == ρ normalize(x) holds exactly in float32.

``count`` is float32 like the rest: exact up to 2**24 samples; beyond that increments
round, but the merge weight n/total stays accurate to ~1e-7 relative, which is harmless.

Everything is float32, jit-able (pass ``rep`` statically, e.g. via functools.partial or
``static_argnames``) and works under jax.vmap (e.g. several seeds).
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np

from symmrl.nets.tying import perm_orbits, symmetrize_map
from symmrl.symmetry import Rep, SignedPerm, as_rep

__all__ = ["RunningStats", "clip_fractions", "init_stats", "normalize", "update_stats"]


@flax.struct.dataclass
class RunningStats:
    """Running moments of observations.

    Attributes:
      mean: ``[size]`` float32.
      var: ``[size]`` float32 (population variance; 1 before any update).
      count: ``[]`` float32, number of samples seen.
    """

    mean: jax.Array
    var: jax.Array
    count: jax.Array


def init_stats(size: int) -> RunningStats:
    """Zero mean, unit variance, zero count (normalize is the identity until updated)."""
    return RunningStats(
        mean=jnp.zeros((size,), jnp.float32),
        var=jnp.ones((size,), jnp.float32),
        count=jnp.zeros((), jnp.float32),
    )


def _symmetric_moments(
    mean: jax.Array, var: jax.Array, rep: Rep
) -> tuple[jax.Array, jax.Array]:
    """Moments of the group-augmented batch, written exactly symmetric."""
    perms, signs = jnp.asarray(rep.perms()), jnp.asarray(rep.signs())  # [G, n]
    g_mean = mean[perms] * signs  # ρ(g)·mean for every g
    aug_mean = g_mean.mean(axis=0)
    aug_var = (var[perms] + (g_mean - aug_mean) ** 2).mean(axis=0)
    t = symmetrize_map(rep)
    idx, sgn = t.index[0], t.sign[0]  # invariant vectors: v = theta[idx] * sgn
    # Read each orbit's value at its representative coordinate, then broadcast it.
    rep_coord = np.zeros(max(t.n_free, 1), dtype=np.int32)
    rep_coord[idx[sgn != 0]] = np.flatnonzero(sgn != 0)
    mean_sym = aug_mean[rep_coord][idx] * sgn[rep_coord[idx]] * sgn
    orbit, _ = perm_orbits(rep)
    _, first = np.unique(orbit, return_index=True)  # one coordinate per orbit
    var_sym = aug_var[first.astype(np.int32)][orbit]
    return mean_sym, var_sym


def update_stats(
    stats: RunningStats, x: jax.Array, rep: Rep | SignedPerm | None = None
) -> RunningStats:
    """Merges the moments of a batch ``x [N, size]`` into ``stats`` (parallel Welford).

    Args:
      stats: the running statistics.
      x: ``[N, size]`` observations (any float dtype; computed in float32).
      rep: if given (a `Rep`, or a `SignedPerm` for C2), the batch moments are those of
        the group-augmented batch, so the statistics stay exactly symmetric.

    Raises:
      ValueError: if ``x`` is not ``[N, size]`` or ``rep`` has another size.
    """
    size = stats.mean.shape[-1]
    if x.ndim != 2 or x.shape[-1] != size:
        raise ValueError(f"update_stats expects x of shape [N, {size}]; got {tuple(x.shape)}")
    x = x.astype(jnp.float32)
    n = jnp.asarray(x.shape[0], jnp.float32)
    b_mean = x.mean(axis=0)
    b_var = ((x - b_mean) ** 2).mean(axis=0)
    if rep is not None:
        rep = as_rep(rep)
        if rep.size != size:
            raise ValueError(f"rep has size {rep.size} but the statistics have size {size}")
        b_mean, b_var = _symmetric_moments(b_mean, b_var, rep)
    total = stats.count + n
    w = n / total
    delta = b_mean - stats.mean
    mean = stats.mean + delta * w
    # M2 merge divided by total: var_a (1-w) + var_b w + delta² w (1-w); all elementwise.
    var = stats.var * (1.0 - w) + b_var * w + delta * delta * (w * (1.0 - w))
    return RunningStats(mean=mean, var=jnp.maximum(var, 0.0), count=total)


def normalize(
    stats: RunningStats, x: jax.Array, clip: float = 10.0, var_floor: float = 1e-8
) -> jax.Array:
    """``clip((x - mean) / sqrt(max(var, var_floor)), ±clip)``, float32, any batch shape.

    The floor keeps constant coordinates (one-hots, a fixed command) finite.
    """
    std = jnp.sqrt(jnp.maximum(stats.var, var_floor))
    y = (x.astype(jnp.float32) - stats.mean) / std
    return jnp.clip(y, -clip, clip)


def clip_fractions(stats: RunningStats, x: jax.Array, clip: float = 10.0,
                   var_floor: float = 1e-8) -> tuple[jax.Array, jax.Array]:
    """How often `normalize` clips ``x [N, size]``: ``(share of all values, share of the
    worst coordinate)``, both ``[]``."""
    std = jnp.sqrt(jnp.maximum(stats.var, var_floor))
    hit = jnp.abs((x.astype(jnp.float32) - stats.mean) / std) > clip
    return jnp.mean(hit), jnp.max(jnp.mean(hit, axis=0))
