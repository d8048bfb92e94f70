"""The CLIs' persistent compilation cache: filled by a first run, off with ''."""

import os
import subprocess
import sys

_RUN = """
import sys, jax
from symmrl import train
assert train.main(["--task", "probe", "--variant", "ppo", "--total-steps", "256",
                   "--num-envs", "16", "--num-steps", "8", "--num-minibatches", "2",
                   "--num-epochs", "1", "--actor-hidden", "8", "--critic-hidden", "8",
                   "--no-progress", "--out", sys.argv[1], "--compile-cache", sys.argv[2]]) == 0
print("cache dir:", jax.config.jax_compilation_cache_dir)
"""


def _run(tmp_path, cache):
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", _RUN, str(tmp_path / "runs"), cache],
                         capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def test_cache_is_filled(tmp_path):
    cache = tmp_path / "cache"
    stdout = _run(tmp_path, str(cache))
    assert f"cache dir: {cache}" in stdout
    assert len(os.listdir(cache)) > 0  # the PPO runner compiles for > 1 s on a CPU


def test_empty_path_leaves_it_off(tmp_path):
    assert "cache dir: None" in _run(tmp_path, "")
