"""Test-session settings and the compiled functions several test files share.

MJX jit on 2 CPU cores costs ~15-45 s per distinct function, so the pure stand_turn env
(DR off) and its jitted reset and step are built once per session, and so are door's
(DR on, pushes and obs noise off; tests/test_door.py and tests/test_view_door.py, on one
xdist worker: group "door_step").

JAX's persistent compilation cache is on for the session, in a fresh temporary directory
that the xdist workers share (so CI's first run and any later run see the same empty
cache): a program compiled twice in one session, in one worker or both, as the CLIs'
programs are (every `train.main` builds its own `Trainer`), or by two `Trainer`s of one
config, is compiled once and loaded the second time (the cache key is the program, not
the Python function). Subprocesses do not inherit it.
"""

import atexit
import importlib.metadata
import os
import shutil
import tempfile

import golden_record

# The suite compiles without XLA's backend optimisations (LLVM -O0, no expensive passes)
# and, on jaxlib 0.10, with XLA's CPU loop emitters instead of its fusion emitters: it is
# compile-bound, and this cuts its time by almost half on 2 CPU cores (764 -> 431 s,
# benchmarks.md "Test-suite time"). The programs are the same; their float32 rounding
# differs in the last bits, so the goldens that a trajectory or training amplifies have an
# ``*.O0.npz`` twin recorded in exactly this mode (tests/golden_record.py `path`).
# The mode is one value, ``SYMMRL_TEST_COMPILE_MODE`` (golden_record.COMPILE_MODE_ENV),
# set here before JAX is imported (it reads its variables once) and in the environment, so
# that the CLI subprocesses the tests start inherit the mode and `path` reads it:
# * "O0": ``JAX_DISABLE_MOST_OPTIMIZATIONS=1`` and ``--xla_cpu_use_fusion_emitters=false``
#   (the twins' mode); only on jaxlib 0.10.x, where the flag was measured (XLA aborts on a
#   flag it does not know, and a jaxlib without it would round differently from the twins);
# * "optimized": JAX's defaults, against the original goldens: on any other jaxlib, or with
#   SYMMRL_TEST_XLA_OPTIMIZE=1.
_MODE = ("O0" if os.environ.get("SYMMRL_TEST_XLA_OPTIMIZE", "0") != "1"
         and importlib.metadata.version("jaxlib").startswith("0.10.") else "optimized")
os.environ[golden_record.COMPILE_MODE_ENV] = _MODE
if _MODE == "O0":
    os.environ["JAX_DISABLE_MOST_OPTIMIZATIONS"] = "1"
    if "fusion_emitters" not in os.environ.get("XLA_FLAGS", ""):
        # XLA reads XLA_FLAGS when its first backend starts (after this, with symmrl's own
        # flag). Loop emitters: door's mirrored-rollout test 26-30 s against 49-50 s of its
        # compile and run (2 cores, jaxlib 0.10.2).
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                                   + " --xla_cpu_use_fusion_emitters=false").strip()

import jax  # noqa: E402
import pytest  # noqa: E402

if _MODE == "O0":  # also if JAX was imported before this file
    jax.config.update("jax_disable_most_optimizations", True)

from symmrl import compile_cache  # noqa: E402

# Set before the first compile: JAX decides once per process whether the cache is used.
# SYMMRL_TEST_COMPILE_CACHE=0 leaves it off (to time the suite without it).
# One directory for the session's processes: pytest's (the first to load this file, with
# -n 0 the only one) makes it and removes it at exit, and xdist's workers, started after,
# inherit its path, so a program one worker compiled loads in the other. (Without
# ``jax_compilation_cache_max_size`` JAX writes entries unlocked; a read of an entry being
# written fails to decode, and JAX then warns and compiles it.)
if os.environ.get("SYMMRL_TEST_COMPILE_CACHE", "1") != "0":
    _CACHE_DIR = os.environ.get("_SYMMRL_TEST_CACHE_DIR")
    if not _CACHE_DIR or not os.path.isdir(_CACHE_DIR):
        _CACHE_DIR = tempfile.mkdtemp(prefix="symmrl-test-jax-cache-")
        os.environ["_SYMMRL_TEST_CACHE_DIR"] = _CACHE_DIR
        atexit.register(shutil.rmtree, _CACHE_DIR, ignore_errors=True)
    jax.config.update("jax_compilation_cache_dir", _CACHE_DIR)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


@pytest.fixture(autouse=True)
def _no_persistent_compile_cache(monkeypatch):
    """The CLIs turn on JAX's persistent cache in ~/.cache; tests call them in-process and
    must not write there (they keep the session's cache above; ``enable`` keeps a
    directory already set, and it is a no-op here anyway).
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


@pytest.fixture(scope="session")
def door_env():
    """``make("door", push=False)``, obs noise off: the pure right-door env, DR on (pushes
    and noise are independent draws, not mirrored)."""
    import symmrl.envs as E

    e = E.make("door", randomize=True, push=False)
    e._noise = False
    return e


@pytest.fixture(scope="session")
def door_reset(door_env):
    return jax.jit(door_env.reset)


@pytest.fixture(scope="session")
def door_step(door_env):
    return jax.jit(door_env.step)
