"""A check each task's tests share (tests/ is on sys.path under pytest): a step reads no
more of the previous physics than MuJoCo's integration state, which is what a checkpoint
with ``physics="integration"`` (`symmrl.ppo.checkpoint`) keeps."""

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.ppo.checkpoint import INTEGRATION_STATE


def graft(onto, source):
    """``source`` with its physics' derived fields (all but `INTEGRATION_STATE`) taken
    from ``onto``'s."""
    data = onto.data.replace(**{f: getattr(source.data, f) for f in INTEGRATION_STATE})
    return source.replace(data=data)


def _np(x):
    return np.asarray(jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key)
                      else x)


def assert_steps_read_only_the_integration_state(step, state, other, actions):
    """Steps ``state`` and ``state`` grafted onto ``other`` (another state of the same
    env, e.g. a fresh reset elsewhere) with each of ``actions``, and asserts that every
    leaf of the two stays bit for bit equal. Also asserts that the graft did change
    derived fields, so that the check can fail."""
    grafted = graft(other, state)
    assert any(not np.array_equal(np.asarray(getattr(state.data, f)),
                                  np.asarray(getattr(grafted.data, f)))
               for f in ("xpos", "cvel", "qacc")), "the graft changed nothing: no check"
    a, b = state, grafted
    for act in actions:
        a, b = step(a, act), step(b, act)
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
            np.testing.assert_array_equal(_np(x), _np(y))
