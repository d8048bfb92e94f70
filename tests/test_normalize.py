"""Tests of symmrl.normalize: Welford merging, exact symmetry with a rep, jit/vmap, edges."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl import symmetry as S
from symmrl.normalize import init_stats, normalize, update_stats

K4 = S.Group.klein()


def c2_rep() -> S.SignedPerm:
    return S.SignedPerm.concat([
        S.polar_vector(), S.axial_vector(), S.quadruped_joints(), S.swap_pair(), S.negated(2),
    ])


def k4_rep() -> S.Rep:
    a, b = K4.generators
    gens = (  # a leg quadruple (regular), a twisted one, and two 1-d characters
        S.SignedPerm.concat([a, S.SignedPerm(a.perm, [-1] * 4), S.negated(1), S.invariant(1)]),
        S.SignedPerm.concat([b, b, S.invariant(1), S.negated(1)]),
    )
    rep = S.Rep(K4, gens)
    rng = np.random.default_rng(0)
    q = S.SignedPerm(rng.permutation(rep.size), rng.choice([-1, 1], rep.size))
    return S.Rep(K4, tuple(q @ g @ q.inverse() for g in rep.generators))


def asymmetric_batches(size, n_batches=4, n=64, seed=0):
    """Skewed data: offsets and scales differ between mirrored coordinates."""
    rng = np.random.default_rng(seed)
    scale, offset = rng.uniform(0.1, 5.0, size), rng.uniform(-3.0, 3.0, size)
    return [
        jnp.asarray(rng.standard_normal((n, size)) * scale + offset, jnp.float32)
        for _ in range(n_batches)
    ]


def run_updates(batches, rep=None):
    stats = init_stats(batches[0].shape[-1])
    update = jax.jit(functools.partial(update_stats, rep=rep))
    for x in batches:
        stats = update(stats, x)
    return stats


def test_init_is_identity():
    x = jnp.asarray([[1.0, -2.0, 30.0]])
    np.testing.assert_array_equal(normalize(init_stats(3), x), jnp.clip(x, -10, 10))


def test_welford_matches_numpy_over_several_batches():
    batches = asymmetric_batches(7, n_batches=5)
    stats = run_updates(batches)
    data = np.concatenate([np.asarray(b, np.float64) for b in batches])
    np.testing.assert_allclose(stats.mean, data.mean(0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(stats.var, data.var(0), rtol=1e-4)
    assert stats.count == len(data)
    assert stats.mean.dtype == stats.var.dtype == jnp.float32


@pytest.mark.parametrize("which", ["c2", "k4"])
def test_symmetric_stats_are_moments_of_augmented_batch(which):
    rep = S.as_rep(c2_rep() if which == "c2" else k4_rep())
    batches = asymmetric_batches(rep.size, n_batches=3)
    stats = run_updates(batches, rep)
    data = np.concatenate([np.asarray(b, np.float64) for b in batches])
    aug = np.concatenate([np.asarray(g(data)) for g in rep.elements])
    np.testing.assert_allclose(stats.mean, aug.mean(0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(stats.var, aug.var(0), rtol=1e-4)


@pytest.mark.parametrize("which", ["c2", "k4"])
def test_normalize_is_exactly_equivariant_after_updates(which):
    rep = S.as_rep(c2_rep() if which == "c2" else k4_rep())
    batches = asymmetric_batches(rep.size, n_batches=5, seed=1)
    stats = run_updates(batches, rep)
    for g in rep.elements:  # exact: mean in the invariant subspace, var constant on orbits
        np.testing.assert_array_equal(g(stats.mean), stats.mean)
        np.testing.assert_array_equal(stats.var[g.perm_array], stats.var)
    x = asymmetric_batches(rep.size, n_batches=1, n=128, seed=2)[0] * 3.0  # some get clipped
    y = normalize(stats, x)
    for g in rep.elements:
        np.testing.assert_array_equal(normalize(stats, g(x)), g(y))
    # The sanity check can fail: plain statistics of the same data break it.
    plain = run_updates(batches)
    g = rep.elements[1]
    assert float(jnp.abs(normalize(plain, g(x)) - g(normalize(plain, x))).max()) > 1e-2


def test_vmap_over_seeds_and_jit():
    rep = c2_rep()
    xs = jnp.stack([asymmetric_batches(rep.size, 1, seed=s)[0] for s in range(3)])  # [3, N, D]
    stats = jax.vmap(lambda _: init_stats(rep.size))(jnp.arange(3))
    update = jax.jit(jax.vmap(functools.partial(update_stats, rep=rep)))
    stats = update(update(stats, xs), xs)
    assert stats.mean.shape == (3, rep.size) and stats.count.shape == (3,)
    one = run_updates([xs[1], xs[1]], rep)
    np.testing.assert_allclose(stats.mean[1], one.mean, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(stats.var[1], one.var, rtol=1e-6)
    static = jax.jit(update_stats, static_argnames="rep")  # rep as a static argument
    np.testing.assert_allclose(static(init_stats(rep.size), xs[0], rep=rep).var,
                               run_updates([xs[0]], rep).var, rtol=1e-6)


def test_constant_coordinate_is_finite_and_clipped():
    x = jnp.asarray(np.c_[np.random.default_rng(0).standard_normal(32), np.full(32, 4.0)],
                    jnp.float32)
    stats = jax.jit(update_stats)(init_stats(2), x)
    assert float(stats.var[1]) == 0.0
    y = jax.jit(normalize)(stats, jnp.asarray([[0.0, 4.0], [0.0, 4.5]]))
    assert bool(jnp.all(jnp.isfinite(y)))
    np.testing.assert_array_equal(y[:, 1], [0.0, 10.0])  # 0.5 / 1e-4 clipped to 10
    assert float(jnp.abs(normalize(stats, jnp.asarray([[1e6, 4.0]]), clip=5.0)).max()) == 5.0


def test_errors():
    with pytest.raises(ValueError, match=r"shape \[N, 3\]; got \(4, 2\)"):
        update_stats(init_stats(3), jnp.zeros((4, 2)))
    with pytest.raises(ValueError, match="rep has size 2 but the statistics have size 3"):
        update_stats(init_stats(3), jnp.zeros((4, 3)), rep=S.swap_pair())
    with pytest.raises(ValueError, match="must be an involution"):
        update_stats(init_stats(3), jnp.zeros((4, 3)), rep=S.SignedPerm([1, 2, 0]))
