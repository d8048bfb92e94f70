"""The CPU deadlock workaround: flag handling, and the stand_turn step that used to hang."""

import os
import subprocess
import sys

import pytest

from symmrl import _xla_flags


def test_flag_appended_once_and_user_value_kept():
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=4"}
    out = _xla_flags.apply(env)
    assert out == ("--xla_force_host_platform_device_count=4 "
                   "--xla_cpu_enable_concurrency_optimized_scheduler=false")
    assert _xla_flags.apply(env) == out  # idempotent
    user = {"XLA_FLAGS": "--xla_cpu_enable_concurrency_optimized_scheduler=true"}
    assert _xla_flags.apply(user) == "--xla_cpu_enable_concurrency_optimized_scheduler=true"
    assert _xla_flags.apply({}) == "--xla_cpu_enable_concurrency_optimized_scheduler=false"


def test_importing_symmrl_sets_the_flag():
    assert "--xla_cpu_enable_concurrency_optimized_scheduler" in os.environ["XLA_FLAGS"]


SCRIPT = """
import jax, jax.numpy as jnp
from symmrl.envs import make
env = make("stand_turn", num_envs=128)
s = jax.jit(env.reset)(jax.random.PRNGKey(0))
s = jax.jit(env.step)(s, jnp.zeros((128, 12)))
print("finite", bool(jnp.isfinite(s.reward).all()))
"""


@pytest.mark.slow  # ~50 s on 2 cores (compiles a 128-env step in a fresh process)
def test_stand_turn_step_at_128_envs_completes():
    """Without the flag this step deadlocked on 2 CPU cores (3 of 3 tries). The default
    suite checks the flag itself: `test_importing_symmrl_sets_the_flag` (set in this
    process before JAX's backends start, so every MJX test here runs with it) and
    `test_flag_appended_once_and_user_value_kept`."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["JAX_PLATFORMS"] = "cpu"
    r = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                       text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "finite True" in r.stdout
