"""InfoSpec: the declared info entries, their mirror, and the check against a reset dict."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl.envs.info_spec import InfoSpec, InfoTerm, PhaseShift, RowsCols, UnitFlip
from symmrl.symmetry import negated, polar_vector, quadruped_joints, quadruped_legs

# shares the session's compiled stand_turn step (conftest `pure_step`) on one xdist worker
pytestmark = pytest.mark.xdist_group("stand_turn_pure")

SPEC = InfoSpec((
    InfoTerm("t", None, "a counter"),
    InfoTerm("clock", PhaseShift(0.5)),
    InfoTerm("cmd", InfoSpec((InfoTerm("heading", negated(1)),
                              InfoTerm("u", UnitFlip((False, True)))))),
    InfoTerm("q", quadruped_joints()),
    InfoTerm("feet", RowsCols(quadruped_legs(1), polar_vector())),
))


def _info():
    return {"t": jnp.asarray(3), "clock": jnp.asarray(0.75),
            "cmd": {"heading": jnp.asarray(0.3), "u": jnp.array([0.2, 0.9])},
            "q": jnp.arange(12.0), "feet": jnp.arange(12.0).reshape(4, 3)}


def test_build_refuses_missing_and_undeclared_entries():
    assert SPEC.build(_info()).keys() == _info().keys()
    with pytest.raises(KeyError, match=r"declared but absent \['t'\]; present but undeclared \['x'\]"):
        SPEC.build({**{k: v for k, v in _info().items() if k != "t"}, "x": 1})
    with pytest.raises(KeyError, match=r"info\['cmd'\] .*undeclared \['vx'\]"):
        SPEC.build({**_info(), "cmd": {**_info()["cmd"], "vx": 0.0}})
    with pytest.raises(ValueError, match="duplicate info entries"):
        InfoSpec((InfoTerm("a", None), InfoTerm("a", None)))


def test_mirror_acts_per_entry_and_is_an_involution():
    m = SPEC.mirror({**_info(), "final_obs": jnp.ones(3)})
    assert int(m["t"]) == 3 and float(m["clock"]) == 0.25
    assert float(m["cmd"]["heading"]) == -float(np.float32(0.3)) and m["cmd"]["heading"].shape == ()
    np.testing.assert_allclose(m["cmd"]["u"], [0.2, 0.1], rtol=1e-6)
    np.testing.assert_array_equal(m["q"], quadruped_joints()(jnp.arange(12.0)))
    feet = np.arange(12.0).reshape(4, 3)
    np.testing.assert_array_equal(m["feet"], feet[[1, 0, 3, 2]] * np.array([1, -1, 1]))
    np.testing.assert_array_equal(m["final_obs"], 1.0)  # undeclared: the wrapper's own
    back = SPEC.mirror(m)
    for a, b in zip(jax.tree.leaves(back), jax.tree.leaves({**_info(), "final_obs": jnp.ones(3)}),
                    strict=True):
        np.testing.assert_allclose(a, b, atol=1e-7)
    assert SPEC.names == ("t", "clock", "cmd", "q", "feet")


def test_stand_turn_declares_every_info_entry_of_its_reset(pure):
    """`reset` builds its info through the spec; the mirror of each declared leaf keeps
    its shape and dtype (a traced check, nothing compiled; the session's env)."""
    env = pure
    state = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    assert set(state.info) == set(env.info_spec.names)
    assert {"dr", "motor", "delay", "feet_z"} <= set(env.legged_info.names)
    mirrored = jax.eval_shape(env.info_spec.mirror, state.info)
    assert jax.tree.structure(mirrored) == jax.tree.structure(state.info)
    for a, b in zip(jax.tree.leaves(mirrored), jax.tree.leaves(state.info), strict=True):
        assert (a.shape, a.dtype) == (b.shape, b.dtype)
