"""Tests of the symmetry core: signed permutations, groups, reps, blocks, observation specs."""

from __future__ import annotations

import pickle

import jax.numpy as jnp
import numpy as np
import pytest

from symmrl import symmetry as S

K4 = S.Group.klein()


def random_signed_perm(rng, n):
    return S.SignedPerm(rng.permutation(n), rng.choice([-1, 1], n))


# --------------------------------------------------------------------------- SignedPerm


def test_apply_matches_matrix_numpy_and_jax():
    rng = np.random.default_rng(0)
    g = random_signed_perm(rng, 6)
    x = rng.standard_normal((3, 6)).astype(np.float32)
    np.testing.assert_array_equal(g(x), x @ g.matrix.T)
    np.testing.assert_array_equal(np.asarray(g(jnp.asarray(x))), g(x))
    np.testing.assert_array_equal(g(x)[:, 0], g.sign[0] * x[:, g.perm[0]])  # the convention


def test_inverse_compose_pow():
    rng = np.random.default_rng(1)
    a, b = random_signed_perm(rng, 7), random_signed_perm(rng, 7)
    x = rng.standard_normal((2, 7))
    assert (a @ a.inverse()).is_identity() and (a.inverse() @ a).is_identity()
    np.testing.assert_array_equal((a @ b)(x), a(b(x)))  # first b, then a
    np.testing.assert_array_equal((a @ b).matrix, a.matrix @ b.matrix)
    assert a**3 == a @ a @ a and (a**-2) == (a.inverse() @ a.inverse()) and (a**0).is_identity()
    np.testing.assert_array_equal(a.inverse().matrix, a.matrix.T)


def test_involution():
    assert S.quadruped_joints().is_involution()
    assert S.SignedPerm([1, 0], [-1, -1]).is_involution()
    assert not S.SignedPerm([1, 0], [1, -1]).is_involution()  # squares to −I on the pair
    assert not S.SignedPerm([1, 2, 0]).is_involution()
    for block in (S.polar_vector(), S.axial_vector(), S.swap_pair(), S.velocity_command(),
                  S.negated(3), S.invariant(2), S.quadruped_legs(2)):
        assert block.is_involution()


def test_concat_is_direct_sum_and_tile():
    a, b = S.polar_vector(), S.swap_pair()
    ab = S.SignedPerm.concat([a, b])
    m = np.zeros((5, 5), np.float32)
    m[:3, :3], m[3:, 3:] = a.matrix, b.matrix
    np.testing.assert_array_equal(ab.matrix, m)
    t = S.quadruped_joints().tile(3)
    assert t.size == 36 and t == S.SignedPerm.concat([S.quadruped_joints()] * 3)
    with pytest.raises(ValueError, match="tile needs n >= 1, got 0"):
        a.tile(0)


def test_from_matrix_roundtrip_eq_hash_pickle_immutable():
    g = random_signed_perm(np.random.default_rng(2), 5)
    assert S.SignedPerm.from_matrix(g.matrix) == g
    assert hash(S.SignedPerm(g.perm, g.sign)) == hash(g)
    assert pickle.loads(pickle.dumps(g)) == g
    with pytest.raises(AttributeError, match="immutable"):
        g.perm = (0, 1, 2, 3, 4)
    with pytest.raises(ValueError, match="row 0 of the matrix is not a signed unit vector"):
        S.SignedPerm.from_matrix(np.ones((2, 2)))


def test_signed_perm_errors():
    with pytest.raises(ValueError, match=r"perm must be a permutation of 0..2; got \[0, 0, 2\]"):
        S.SignedPerm([0, 0, 2])
    with pytest.raises(ValueError, match="sign has 2 entries but perm has 3"):
        S.SignedPerm([0, 1, 2], [1, 1])
    bad_sign = r"sign entries must be \+1 or -1; bad \(index, value\): \[\(1, 2\)\]"
    with pytest.raises(ValueError, match=bad_sign):
        S.SignedPerm([0, 1], [1, 2])
    with pytest.raises(ValueError, match=r"size 3 applied to an array whose last axis is 4"):
        S.polar_vector()(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="cannot compose sizes 3 and 2"):
        S.polar_vector() @ S.swap_pair()
    with pytest.raises(TypeError, match="expected a SignedPerm, got list"):
        S.SignedPerm.concat([[0, 1]])


# --------------------------------------------------------------------------- groups, reps


@pytest.mark.parametrize("group, order", [(S.C2, 2), (K4, 4), (S.Group.cyclic(3), 3)])
def test_group_closure_and_table(group, order):
    assert group.order == order and group.elements[0].is_identity()
    els = set(group.elements)
    for a in group.elements:
        for b in group.elements:
            assert a @ b in els  # closed
    t = group.table
    for row in (*t, *t.T):  # a Latin square: every element once per row and column
        assert sorted(row) == list(range(order))
    for i, a in enumerate(group.elements):
        for j, b in enumerate(group.elements):
            assert group.elements[t[i, j]] == a @ b


def test_k4_is_two_commuting_involutions():
    a, b = K4.generators
    assert a.is_involution() and b.is_involution() and a @ b == b @ a
    assert all((g @ g).is_identity() for g in K4.elements)  # every element has order ≤ 2


def test_group_errors():
    with pytest.raises(ValueError, match="at least one generator"):
        S.Group(())
    with pytest.raises(ValueError, match=r"generators must act on one space; sizes \[2, 3\]"):
        S.Group((S.swap_pair(), S.SignedPerm([1, 2, 0])))


def test_rep_elements_are_a_homomorphism():
    a, b = K4.generators
    gens = (S.SignedPerm.concat([a, S.negated(1)]), S.SignedPerm.concat([b, S.invariant(1)]))
    rep = S.Rep(K4, gens)
    for i, gi in enumerate(rep.elements):
        for j, gj in enumerate(rep.elements):
            assert rep.elements[K4.table[i, j]] == gi @ gj
    assert rep.elements[0].is_identity()
    assert rep.matrices().shape == (4, 5, 5) and rep.perms().shape == rep.signs().shape == (4, 5)


def test_rep_errors_and_as_rep():
    with pytest.raises(ValueError, match="violate its relations.*must be an involution"):
        S.Rep(S.C2, (S.SignedPerm([1, 2, 0]),))
    with pytest.raises(ValueError, match="K4 has 2 generators; got 1 images"):
        S.Rep(K4, (S.swap_pair(),))
    with pytest.raises(ValueError, match=r"must have one size; got \[2, 3\]"):
        S.Rep(K4, (S.swap_pair(), S.invariant(3)))
    with pytest.raises(ValueError, match="must be an involution"):
        S.as_rep(S.SignedPerm([1, 2, 0]))
    with pytest.raises(ValueError, match="stands for a C2 representation; for K4"):
        S.as_rep(S.swap_pair(), K4)
    with pytest.raises(TypeError, match="expected a Rep or SignedPerm, got int"):
        S.as_rep(3)
    k4 = S.Rep(K4, K4.generators)
    with pytest.raises(ValueError, match="representation of K4, expected C2"):
        S.as_rep(k4, S.C2)
    with pytest.raises(ValueError, match="cannot add representations"):
        S.Rep.direct_sum([k4, S.as_rep(S.swap_pair())])
    assert S.as_rep(k4) is k4 and S.as_rep(S.swap_pair()).group is S.C2


def test_rep_direct_sum_tile_multiplicities_projector():
    j = S.as_rep(S.quadruped_joints())
    assert j.multiplicities() == (6, 6)
    obs = S.as_rep(S.velocity_command()).concat(S.quadruped_joints(), S.swap_pair())
    assert obs.size == 17 and obs.generators[0] == S.SignedPerm.concat(
        [S.velocity_command(), S.quadruped_joints(), S.swap_pair()])
    assert obs.tile(2).generators[0] == obs.generators[0].tile(2)
    p = obs.invariant_projector()
    np.testing.assert_allclose(p @ p, p)
    x = np.random.default_rng(0).standard_normal(17)
    np.testing.assert_allclose(obs.elements[1].matrix @ (p @ x), p @ x)
    assert round(np.trace(p)) == obs.multiplicities()[0]
    with pytest.raises(ValueError, match="defined for C2"):
        S.Rep(K4, K4.generators).multiplicities()


def test_quadruped_blocks():
    q = np.arange(12.0) + 1  # FL, FR, RL, RR × (hip, thigh, calf)
    m = S.quadruped_joints()(q)
    np.testing.assert_array_equal(m[:3], [-4, 5, 6])  # FL gets FR, hip abduction negated
    np.testing.assert_array_equal(m[6:9], [-10, 11, 12])  # RL gets RR
    np.testing.assert_array_equal(S.quadruped_legs()(np.arange(4.0)), [1, 0, 3, 2])
    assert S.leg_perm_joints([1, 0, 3, 2], S.QUADRUPED_JOINT_SIGN) == S.quadruped_joints()
    with pytest.raises(ValueError, match="joint_signs has 5 entries; need 3 or 12"):
        S.leg_perm_joints([1, 0, 3, 2], [1] * 5, 3)


# --------------------------------------------------------------------------- obs specs


def _spec():
    return S.ObsSpec((
        S.Term("gravity", S.polar_vector()),
        S.Term("command", S.velocity_command()),
        S.Term("q", S.quadruped_joints()),
        S.Term("clock", S.swap_pair()),
    ))


def test_obs_spec_slices_and_rep():
    spec = _spec()
    assert spec.size == spec.frame_size == 20 and spec.names == ("gravity", "command", "q", "clock")
    assert spec.slice("command") == slice(3, 6) and spec.slice("clock") == slice(18, 20)
    x = np.arange(20.0)
    for name in spec.names:  # each term's slice transforms by the term's rep
        sl = spec.slice(name)
        np.testing.assert_array_equal(spec.rep(x)[sl], spec.term(name).rep(x[sl]))


def test_obs_spec_stacking_frames():
    st = _spec().stack(3)
    assert st.size == 60 and st.frames == 3
    assert st.slice("q", frame=0) == slice(6, 18) and st.slice("q") == slice(46, 58)
    assert st.slice("q", frame=-3) == st.slice("q", frame=0)
    assert st.rep.generators[0] == _spec().rep.generators[0].tile(3)
    with pytest.raises(IndexError, match="frame 3 out of range for 3 frames"):
        st.slice("q", frame=3)
    with pytest.raises(ValueError, match="stack\\(\\) applies to a single-frame spec"):
        st.stack(2)
    with pytest.raises(KeyError, match="unknown observation term 'foo'"):
        st.slice("foo")


def test_obs_spec_build_and_errors():
    spec = _spec()
    values = {t.name: np.full(t.size, i, np.float32) for i, t in enumerate(spec.terms)}
    x = spec.build(values)
    np.testing.assert_array_equal(x[spec.slice("q")], 2.0)
    with pytest.raises(KeyError, match=r"missing: \['clock'\]; unexpected: \['foo'\]"):
        spec.build({**{k: v for k, v in values.items() if k != "clock"}, "foo": np.zeros(1)})
    with pytest.raises(ValueError, match="term 'q' has size 11, spec says 12"):
        spec.build({**values, "q": np.zeros(11)})
    with pytest.raises(ValueError, match=r"duplicate observation term names: \['q'\]"):
        S.ObsSpec((S.Term("q", S.invariant()), S.Term("q", S.negated())))
    with pytest.raises(KeyError, match="unknown observation term 'v'; terms: gravity, command"):
        spec.term("v")


def test_mdp_symmetry_checks_groups():
    k4 = S.Rep(K4, K4.generators)
    sym = S.MDPSymmetry(S.swap_pair(), S.swap_pair(), S.negated(1))
    assert sym.group is S.C2 and isinstance(sym.action, S.Rep)
    with pytest.raises(ValueError, match="must represent one group"):
        S.MDPSymmetry(S.swap_pair(), k4, S.negated(1))
