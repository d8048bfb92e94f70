"""The CLIs' persistent compilation cache: filled by a first run, off with ''."""

import os
import subprocess
import sys

import pytest

_RUN = """
import sys, jax
from symmrl import train
assert train.main(["--task", "probe", "--variant", "ppo", "--total-steps", "256",
                   "--num-envs", "16", "--num-steps", "8", "--num-minibatches", "2",
                   "--num-epochs", "1", "--actor-hidden", "8", "--critic-hidden", "8",
                   "--no-progress", "--out", sys.argv[1], "--compile-cache", sys.argv[2]]) == 0
print("cache dir:", jax.config.jax_compilation_cache_dir)
"""


def _run(script, *args):
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", script, *args],
                         capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


# slow since session 18 (~16-38 s on 2 cores: a fresh process compiles a training run),
# to keep the default suite under CI's 10 minutes; the default suite keeps the CLI's path
# that turns the cache off (below) and uses the cache itself (tests/conftest.py).
@pytest.mark.slow
def test_cache_is_filled(tmp_path):
    cache = tmp_path / "cache"
    stdout = _run(_RUN, str(tmp_path / "runs"), str(cache))
    assert f"cache dir: {cache}" in stdout
    assert len(os.listdir(cache)) > 0  # the PPO runner compiles for > 1 s on a CPU


_EVAL = """
import sys, jax
from symmrl import eval as ev
assert ev.main(["--run", sys.argv[1], "--compile-cache", ""]) == 2  # no run: exits early
print("cache dir:", jax.config.jax_compilation_cache_dir)
"""


def test_empty_path_leaves_it_off(tmp_path):
    """Through a CLI that turns the cache on before its work (here: eval of no run)."""
    assert "cache dir: None" in _run(_EVAL, str(tmp_path / "none"))
