"""XLA flags symmrl sets before JAX starts its backends.

``--xla_cpu_enable_concurrency_optimized_scheduler=false``: with the default (true), the
XLA CPU runtime of jax 0.10.2 deadlocks executing the stand_turn MJX step for some batch
sizes (all threads parked, 0 % CPU; reproduced 3 of 3 times with 128 envs for one step and
with a 512-env rollout on 2 cores). With false it runs, at the same speed (64 envs:
2,643 vs 2,683 env steps/s). The flag only touches the CPU backend. A flag the user set
in ``XLA_FLAGS`` is kept as given, and nothing changes if JAX's backends already exist.
"""

from __future__ import annotations

import os

FLAGS = {"xla_cpu_enable_concurrency_optimized_scheduler": "false"}


def apply(environ=os.environ) -> str:
    """Appends each flag of `FLAGS` that ``XLA_FLAGS`` does not mention; returns the result."""
    current = environ.get("XLA_FLAGS", "")
    extra = [f"--{k}={v}" for k, v in FLAGS.items() if f"--{k}" not in current]
    if extra:
        environ["XLA_FLAGS"] = " ".join([current, *extra]).strip()
    return environ.get("XLA_FLAGS", "")
