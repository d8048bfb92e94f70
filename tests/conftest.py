"""Test-session settings and the compiled stand_turn functions several test files share.

MJX jit on 2 CPU cores costs ~15 s per distinct function, so the pure stand_turn env
(DR off) and its jitted reset and step are built once per session.
"""

import jax
import pytest

from symmrl import compile_cache


@pytest.fixture(autouse=True)
def _no_persistent_compile_cache(monkeypatch):
    """The CLIs turn on JAX's persistent cache in ~/.cache; tests call them in-process and
    must not write there (and a shared cache would make tests depend on earlier runs).
    tests/test_compile_cache.py checks the real `enable` in subprocesses."""
    monkeypatch.setattr(compile_cache, "enable", lambda path=None: None)


@pytest.fixture(scope="session")
def pure():
    """``make("stand_turn", randomize=False)``: the pure, unbatched env without DR."""
    import symmrl.envs as E

    return E.make("stand_turn", randomize=False)


@pytest.fixture(scope="session")
def pure_reset(pure):
    return jax.jit(pure.reset)


@pytest.fixture(scope="session")
def pure_step(pure):
    return jax.jit(pure.step)
