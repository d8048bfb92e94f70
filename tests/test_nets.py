"""Tests of symmrl.nets: exact equivariance for random reps and random params, DoF counts,
init scale, dense export, the Gaussian heads, the factory and the error messages."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl import symmetry as S
from symmrl.nets import (
    MLP,
    EquivariantMLP,
    EquivariantPolicy,
    InvariantMLP,
    MLPPolicy,
    count_params,
    distribution,
    export_dense,
    make_actor_critic,
    param_counts,
)
from symmrl.nets.tying import perm_orbits, regular_rep, tying

K4 = S.Group.klein()
RTOL = 1e-5


def rbg_key(seed: int) -> jax.Array:
    """A typed "rbg" key: compiles far faster than threefry on 2 shared CPU cores."""
    return jax.random.key(seed, impl="rbg")


# --------------------------------------------------------------------------- helpers


def random_signed_perm(rng: np.random.Generator, n: int) -> S.SignedPerm:
    return S.SignedPerm(rng.permutation(n), rng.choice([-1, 1], n))


def conjugate(rep: S.Rep, q: S.SignedPerm) -> S.Rep:
    """q ρ q⁻¹: the same rep in scrambled, sign-flipped coordinates."""
    return S.Rep(rep.group, tuple(q @ g @ q.inverse() for g in rep.generators))


def random_c2_rep(rng: np.random.Generator, n: int) -> S.SignedPerm:
    """A random signed-permutation involution of size n (fixed ±1 points, signed swaps)."""
    blocks, left = [], n
    while left:
        kind = rng.integers(3) if left >= 2 else rng.integers(2)
        if kind == 2:
            s = int(rng.choice([-1, 1]))
            blocks.append(S.SignedPerm([1, 0], [s, s]))
            left -= 2
        else:
            blocks.append(S.negated(1) if kind else S.invariant(1))
            left -= 1
    q = random_signed_perm(rng, n)
    g = q @ S.SignedPerm.concat(blocks) @ q.inverse()
    assert g.is_involution()
    return g


def _k4_block(rng: np.random.Generator) -> tuple[S.SignedPerm, S.SignedPerm]:
    kind = rng.integers(3)
    c = [int(s) for s in rng.choice([-1, 1], 2)]  # a character to twist with
    if kind == 0:  # a one-dimensional character
        return S.SignedPerm([0], [c[0]]), S.SignedPerm([0], [c[1]])
    if kind == 1:  # two-dimensional: a swaps, b = ±I
        return S.SignedPerm([1, 0], [c[0]] * 2), S.SignedPerm([0, 1], [c[1]] * 2)
    a, b = K4.generators  # the regular representation, twisted by a character
    return S.SignedPerm(a.perm, [c[0]] * 4), S.SignedPerm(b.perm, [c[1]] * 4)


def random_k4_rep(rng: np.random.Generator, n_blocks: int) -> S.Rep:
    blocks = [_k4_block(rng) for _ in range(n_blocks)]
    rep = S.Rep(K4, (S.SignedPerm.concat([b[0] for b in blocks]),
                     S.SignedPerm.concat([b[1] for b in blocks])))
    return conjugate(rep, random_signed_perm(rng, rep.size))


def random_params(module, x, seed=0, scale=0.5):
    """Random variables for ``module`` (numpy draws into the init shapes; no jax PRNG)."""
    rng = np.random.default_rng(seed)
    shapes = jax.eval_shape(module.init, jax.random.PRNGKey(0), x)
    return jax.tree_util.tree_map(
        lambda s: jnp.asarray(scale * rng.standard_normal(s.shape), s.dtype), shapes
    )


def perturb(variables, seed=0, scale=0.5):
    rng = np.random.default_rng(seed)
    return jax.tree_util.tree_map(
        lambda p: p + jnp.asarray(scale * rng.standard_normal(p.shape), p.dtype), variables
    )


def randn(seed, *shape):
    return jnp.asarray(np.random.default_rng(seed).standard_normal(shape), jnp.float32)


def rel_err(a, b) -> float:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-30))


def equivariance_error(module, rin, rout, seed, batch=16) -> float:
    """max over group elements of |f(ρ_in x) − ρ_out f(x)| / |f|, at random params."""
    x = randn(seed, batch, rin.size)
    variables = random_params(module, x, seed + 1)
    apply = jax.jit(module.apply)
    fx = apply(variables, x)
    errs = []
    for gi in range(rin.group.order):
        fgx = apply(variables, rin.elements[gi](x))
        target = fx if rout is None else rout.elements[gi](fx)
        errs.append(rel_err(fgx, target))
    return max(errs)


# --------------------------------------------------------------------------- equivariance


@pytest.mark.parametrize("seed", range(4))
def test_equivariant_mlp_random_c2_reps_random_params(seed):
    rng = np.random.default_rng(seed)
    gin = random_c2_rep(rng, int(rng.integers(3, 12)))
    gout = random_c2_rep(rng, int(rng.integers(1, 7)))
    net = EquivariantMLP(gin, gout, (8, 6), "elu")  # bare SignedPerms: C2
    err = equivariance_error(net, S.as_rep(gin), S.as_rep(gout), seed)
    assert err < RTOL


@pytest.mark.parametrize("seed", range(3))
def test_equivariant_and_invariant_mlp_k4(seed):
    rng = np.random.default_rng(100 + seed)
    rin, rout = random_k4_rep(rng, 3), random_k4_rep(rng, 2)
    assert equivariance_error(EquivariantMLP(rin, rout, (8, 12), "tanh"), rin, rout, seed) < RTOL
    assert equivariance_error(InvariantMLP(rin, (8, 4)), rin, None, seed) < RTOL


def test_invariant_mlp_c2_random_params():
    rng = np.random.default_rng(7)
    g = random_c2_rep(rng, 9)
    assert equivariance_error(InvariantMLP(g, (6, 4)), S.as_rep(g), None, 0) < RTOL


def test_a_wrong_rep_is_detected():
    """The check can fail: the same net is not equivariant for a different output action."""
    rng = np.random.default_rng(3)
    gin, gout = random_c2_rep(rng, 8), S.SignedPerm([1, 0, 2], [1, 1, 1])
    net = EquivariantMLP(gin, gout, (8,))
    wrong = S.as_rep(S.SignedPerm([0, 1, 2], [1, 1, -1]))
    assert equivariance_error(net, S.as_rep(gin), wrong, 0) > 1e-2


def test_dof_equals_character_formula():
    """One free parameter per sign-consistent orbit = dim Hom_G(ρ_in, ρ_out)."""
    rng = np.random.default_rng(11)
    pairs = [(S.as_rep(random_c2_rep(rng, 7)), S.as_rep(random_c2_rep(rng, 5))) for _ in range(3)]
    pairs += [(random_k4_rep(rng, 3), random_k4_rep(rng, 3)) for _ in range(3)]
    pairs.append((regular_rep(K4, 3), regular_rep(K4, 2)))
    for rin, rout in pairs:
        chi_in = np.trace(rin.matrices(), axis1=1, axis2=2)
        chi_out = np.trace(rout.matrices(), axis1=1, axis2=2)
        dim = round(float(chi_in @ chi_out) / rin.group.order)
        assert tying(rout, rin).n_free == dim


def test_forced_zero_layer():
    """Invariant inputs cannot produce a sign-flipped output: no free parameters at all."""
    net = EquivariantMLP(S.invariant(2), S.negated(1), ())
    x = randn(0, 4, 2)
    shapes = jax.eval_shape(net.init, jax.random.PRNGKey(0), x)
    assert count_params(shapes) == 0
    np.testing.assert_array_equal(jax.jit(net.apply)(random_params(net, x), x), 0.0)


def test_history_tiled_stand_turn_rep():
    frame = S.SignedPerm.concat([
        S.polar_vector(), S.polar_vector(), S.SignedPerm([0, 1, 2], [-1, 1, -1]),
        S.quadruped_joints(), S.quadruped_joints(), S.quadruped_joints(), S.swap_pair(),
    ])
    obs = frame.tile(3)
    assert obs.size == 141
    net = EquivariantMLP(obs, S.quadruped_joints(), (16, 8))
    assert equivariance_error(net, S.as_rep(obs), S.as_rep(S.quadruped_joints()), 1) < RTOL


# --------------------------------------------------------------------------- counts, init


def go1_obs():
    return S.SignedPerm.concat([S.invariant(24), S.negated(24)])


def test_param_counts_known_numbers():
    actor = EquivariantMLP(go1_obs(), S.quadruped_joints(), (512, 256, 128))
    critic = InvariantMLP(go1_obs(), (512, 256, 128))
    assert param_counts(actor) == (95_430, 190_860)
    assert param_counts(critic) == (94_721, 189_441)
    assert param_counts(MLP((512, 256, 128), 12), in_size=48) == (190_860, 190_860)
    x = jnp.zeros((1, 48))
    key = jax.random.PRNGKey(0)
    assert count_params(jax.eval_shape(actor.init, key, x)) == 95_430
    assert count_params(jax.eval_shape(critic.init, key, x)) == 94_721
    policy = EquivariantPolicy(go1_obs(), S.quadruped_joints(), (512, 256, 128))
    assert param_counts(policy) == (95_430 + 6, 190_860 + 12)  # log-std: 6 orbits vs 12
    ac = make_actor_critic("equivariant", S.MDPSymmetry(go1_obs(), go1_obs(), S.quadruped_joints()),
                           (512, 256, 128), (512, 256, 128))
    assert param_counts(ac) == (95_436 + 94_721, 190_872 + 189_441)


def _layer_stds(module, x, n_keys=4):
    """Mean over n_keys inits of the std of every layer's pre-activation (one compile)."""

    def stds(key):
        variables = module.init(key, x)
        _, state = module.apply(variables, x, capture_intermediates=True)
        inter = state["intermediates"]
        names = sorted(k for k in inter if k != "__call__")
        return jnp.stack([jnp.std(inter[k]["__call__"][0]) for k in names])

    keys = jax.random.split(rbg_key(0), n_keys)
    return np.asarray(jax.jit(jax.vmap(stds))(keys)).mean(axis=0)


def test_init_activation_scale_matches_dense():
    x = randn(1, 512, 48)
    hidden = (128, 64, 32)
    for eq, dense in [
        (EquivariantMLP(go1_obs(), S.quadruped_joints(), hidden), MLP(hidden, 12)),
        (InvariantMLP(go1_obs(), hidden), MLP(hidden, 1)),
    ]:
        s_eq, s_dense = _layer_stds(eq, x), _layer_stds(dense, x)
        assert len(s_eq) == len(s_dense) == 4
        np.testing.assert_allclose(s_eq, s_dense, rtol=0.2)


# --------------------------------------------------------------------------- export


@pytest.mark.parametrize("group", ["c2", "k4"])
def test_export_dense_equals(group):
    rng = np.random.default_rng(5)
    if group == "c2":
        rin, rout = S.as_rep(random_c2_rep(rng, 10)), S.as_rep(random_c2_rep(rng, 4))
        hidden = (8, 6)
    else:
        rin, rout = random_k4_rep(rng, 3), random_k4_rep(rng, 2)
        hidden = (8, 12)
    x = randn(0, 32, rin.size)
    for net in (EquivariantMLP(rin, rout, hidden), InvariantMLP(rin, hidden)):
        variables = random_params(net, x, seed=2)
        mlp, dense_vars = export_dense(net, variables)
        assert isinstance(mlp, MLP)
        y = jax.jit(net.apply)(variables, x)
        y_dense = jax.jit(mlp.apply)(dense_vars, x)
        y_dense = y_dense[..., 0] if isinstance(net, InvariantMLP) else y_dense
        assert rel_err(y_dense, y) <= 1e-6
        assert count_params(dense_vars) == param_counts(net)[1]


# --------------------------------------------------------------------------- policies


def _mirror_logp_gap(policy, obs_rep, act_rep, seed=0):
    obs = randn(seed, 64, obs_rep.size)
    variables = random_params(policy, obs, seed + 1, scale=0.3)
    apply = jax.jit(policy.apply)
    mean, log_std = apply(variables, obs)
    act = mean + jnp.exp(log_std) * randn(seed + 2, *mean.shape)
    m2, ls2 = apply(variables, obs_rep(obs))
    lp = distribution.log_prob(mean, log_std, act)
    lp_mirror = distribution.log_prob(m2, ls2, act_rep(act))
    return float(jnp.max(jnp.abs(lp_mirror - lp)) / jnp.max(jnp.abs(lp)))


def test_policy_log_prob_invariant_under_mirror():
    obs_rep, act_rep = go1_obs(), S.quadruped_joints()
    eq = EquivariantPolicy(obs_rep, act_rep, (16, 8))
    assert _mirror_logp_gap(eq, obs_rep, act_rep) < RTOL
    plain = MLPPolicy((16, 8), act_rep.size)  # the sanity check can fail
    assert _mirror_logp_gap(plain, obs_rep, act_rep) > 1e-2


def test_log_std_tied_per_orbit():
    pol = EquivariantPolicy(go1_obs(), S.quadruped_joints(), (8,))
    shapes = jax.eval_shape(pol.init, jax.random.PRNGKey(0), jnp.zeros((1, 48)))
    assert shapes["params"]["log_std_free"].shape == (6,)
    orbit, n = perm_orbits(S.as_rep(S.quadruped_joints()))
    assert n == 6 and all(orbit[i] == orbit[j] for i, j in enumerate(S.QUADRUPED_JOINT_PERM))
    k4_act = random_k4_rep(np.random.default_rng(0), 3)
    orbit_k4, n_k4 = perm_orbits(k4_act)
    for g in k4_act.elements:  # constant on orbits, and only there
        np.testing.assert_array_equal(orbit_k4, orbit_k4[g.perm_array])
    assert n_k4 == len({frozenset(int(g.perm[i]) for g in k4_act.elements)
                        for i in range(k4_act.size)})
    k4_pol = EquivariantPolicy(random_k4_rep(np.random.default_rng(1), 2), k4_act, (8,))
    v = jax.eval_shape(k4_pol.init, jax.random.PRNGKey(0), jnp.zeros((1, k4_pol.obs_rep.size)))
    assert v["params"]["log_std_free"].shape == (n_k4,)


def test_distribution_functions():
    mean = jnp.array([[0.5, -1.0, 2.0]])
    log_std = jnp.log(jnp.array([0.5, 1.0, 2.0]))
    act = jnp.array([[0.0, 0.0, 1.0]])
    want = jax.scipy.stats.norm.logpdf(act, mean, jnp.exp(log_std)).sum(-1)
    np.testing.assert_allclose(distribution.log_prob(mean, log_std, act), want, rtol=1e-6)
    want_h = 0.5 * jnp.log(2 * jnp.pi * jnp.e * jnp.exp(2 * log_std)).sum()
    np.testing.assert_allclose(distribution.entropy(log_std), want_h, rtol=1e-6)
    assert distribution.entropy(log_std).shape == ()
    draws = distribution.sample(jax.random.PRNGKey(0), jnp.ones((20000, 3)), log_std)
    np.testing.assert_allclose(draws.mean(0), 1.0, atol=0.05)
    np.testing.assert_allclose(draws.std(0), jnp.exp(log_std), rtol=0.05)


# --------------------------------------------------------------------------- factory


def _symmetry():
    critic = S.SignedPerm.concat([go1_obs(), S.polar_vector()])
    return S.MDPSymmetry(go1_obs(), critic, S.quadruped_joints())


@pytest.mark.parametrize("kind", ["mlp", "equivariant"])
def test_actor_critic_init_vmap_jit(kind):
    ac = make_actor_critic(kind, _symmetry(), (16, 8), (8,), init_std=0.5)
    seeds = jax.jit(jax.vmap(ac.init))(jax.random.split(rbg_key(2), 2))  # 2 seeds
    params = jax.tree_util.tree_map(lambda p: p[0], seeds)
    assert set(params) == {"actor", "critic"}
    log_std_name = "log_std" if kind == "mlp" else "log_std_free"
    np.testing.assert_allclose(params["actor"]["params"][log_std_name], math.log(0.5), rtol=1e-6)
    obs = randn(1, 3, 5, 48)
    mean, log_std = jax.jit(ac.actor_apply)(params["actor"], obs)
    assert mean.shape == (3, 5, 12) and log_std.shape == (12,)
    critic = jax.jit(jax.vmap(ac.critic_apply, in_axes=(0, None)))
    values = critic(seeds["critic"], randn(2, 3, 5, 51))
    assert values.shape == (2, 3, 5)
    assert not np.allclose(values[0], values[1])  # the seeds differ


def test_actor_critic_equivariant_exact_and_export():
    sym = _symmetry()
    ac = make_actor_critic("equivariant", sym, (16, 8), (8, 4), activation="tanh")
    shapes = jax.eval_shape(ac.init, jax.random.PRNGKey(0))
    rng = np.random.default_rng(0)
    params = jax.tree_util.tree_map(
        lambda s: jnp.asarray(0.3 * rng.standard_normal(s.shape), s.dtype), shapes
    )
    obs, cobs = randn(2, 32, 48), randn(3, 32, 51)
    actor, critic = jax.jit(ac.actor_apply), jax.jit(ac.critic_apply)
    mean, log_std = actor(params["actor"], obs)
    mean_m, log_std_m = actor(params["actor"], sym.obs(obs))
    assert rel_err(mean_m, sym.action(mean)) < RTOL
    np.testing.assert_array_equal(log_std_m, jnp.abs(sym.action.elements[1].matrix) @ log_std)
    v = critic(params["critic"], cobs)
    assert rel_err(critic(params["critic"], sym.critic_obs(cobs)), v) < RTOL
    dense_ac, dense_params = ac.export_dense(params)
    assert dense_ac.kind == "mlp"
    dm, dls = jax.jit(dense_ac.actor_apply)(dense_params["actor"], obs)
    assert rel_err(dm, mean) <= 1e-6
    np.testing.assert_array_equal(dls, log_std)
    assert rel_err(jax.jit(dense_ac.critic_apply)(dense_params["critic"], cobs), v) <= 1e-6
    fresh = jax.tree_util.tree_structure(jax.eval_shape(dense_ac.init, jax.random.PRNGKey(0)))
    assert jax.tree_util.tree_structure(dense_params) == fresh


# --------------------------------------------------------------------------- errors


def _init_shapes(module, size):
    return jax.eval_shape(module.init, jax.random.PRNGKey(0), jnp.zeros((2, size)))


def test_error_non_multiple_width():
    with pytest.raises(ValueError, match=r"hidden width 7 .*\|G\| = 2"):
        make_actor_critic("equivariant", _symmetry(), (16, 7), (8,))
    rin = random_k4_rep(np.random.default_rng(0), 2)
    with pytest.raises(ValueError, match=r"hidden width 6 .*\|G\| = 4"):
        _init_shapes(EquivariantMLP(rin, rin, (6,)), rin.size)


def test_error_bad_kind():
    msg = "unknown network kind 'cnn'; choose one of: equivariant, mlp"
    with pytest.raises(ValueError, match=msg):
        make_actor_critic("cnn", _symmetry(), (8,), (8,))


def test_error_non_involution_signed_perm():
    not_inv = S.SignedPerm([1, 2, 0])
    with pytest.raises(ValueError, match="must be an involution"):
        _init_shapes(EquivariantMLP(not_inv, S.invariant(1), (4,)), 3)


def test_error_size_mismatch_and_group_mismatch():
    with pytest.raises(ValueError, match=r"last axis is 48 .*got shape \(2, 47\)"):
        _init_shapes(EquivariantMLP(go1_obs(), S.quadruped_joints(), (8,)), 47)
    with pytest.raises(ValueError, match=r"last axis is 48 .*got shape \(2, 47\)"):
        _init_shapes(InvariantMLP(go1_obs(), (8,)), 47)
    with pytest.raises(ValueError, match="representation of K4, expected C2"):
        EquivariantMLP(go1_obs(), random_k4_rep(np.random.default_rng(0), 1), (8,)).reps()
    with pytest.raises(ValueError, match="unknown activation 'swish'"):
        _init_shapes(MLP((4,), 1, "swish"), 3)
    with pytest.raises(ValueError, match="needs in_size"):
        param_counts(MLP((4,), 1))
