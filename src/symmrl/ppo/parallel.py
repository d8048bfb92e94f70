"""Data parallelism with JAX's own distribution: a `Mesh`, `NamedSharding`, one `jit`.

The env batch (every leaf of ``TrainState.env_state``) is split over the mesh axis
``"env"``; parameters, optimiser state, normalisers, keys and counters are replicated.
The update itself is unchanged: under `jax.jit` with these shardings XLA (GSPMD)
partitions the rollout along the env axis and inserts the cross-device reductions that
the global means in GAE normalisation, the losses and the normaliser statistics need,
so gradients are reduced across devices and every device applies the same update. The
result equals a single-device run up to the order of floating-point reductions.

Several hosts: call `initialize_distributed()` first (it wraps
`jax.distributed.initialize`); `jax.devices()` then lists the devices of every host and
the same mesh spans them.
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

ENV_AXIS = "env"


def initialize_distributed(**kwargs: Any) -> None:
    """Joins a multi-host run (coordinator address etc. from kwargs or the environment)."""
    jax.distributed.initialize(**kwargs)


def make_mesh(devices: int | None = None) -> Mesh:
    """A 1-D mesh over the first ``devices`` devices (default: all of them).

    Raises:
      ValueError: if more devices are asked for than exist, or fewer than one.
    """
    available = jax.devices()
    n = len(available) if devices is None else devices
    if not 1 <= n <= len(available):
        raise ValueError(
            f"--devices {n} is not available: this process sees {len(available)} "
            f"{available[0].platform} device(s); choose 1..{len(available)}"
        )
    return Mesh(np.asarray(available[:n]), (ENV_AXIS,))


def check_divisible(num_envs: int, mesh: Mesh) -> None:
    """Raises ValueError unless the env batch splits evenly over the mesh."""
    n = mesh.devices.size
    if num_envs % n:
        raise ValueError(
            f"num_envs {num_envs} must be divisible by the number of devices {n}; "
            f"e.g. use --num-envs {num_envs // n * n or n}"
        )


def state_shardings(state: Any, mesh: Mesh, seeds: int = 1) -> Any:
    """Shardings for a `TrainState` (or its abstract shape): env leaves split, rest copied.

    Args:
      state: a `TrainState` (arrays or `jax.ShapeDtypeStruct`s).
      mesh: from `make_mesh`.
      seeds: when > 1 every leaf has a leading seed axis and the env axis is the second.
    """
    replicated = NamedSharding(mesh, PartitionSpec())
    env_spec = PartitionSpec(None, ENV_AXIS) if seeds > 1 else PartitionSpec(ENV_AXIS)
    split = NamedSharding(mesh, env_spec)
    env_shardings = jax.tree.map(lambda _: split, state.env_state)
    rest = jax.tree.map(lambda _: replicated, state.replace(env_state=None))
    return rest.replace(env_state=env_shardings)


def shard_state(state: Any, mesh: Mesh, seeds: int = 1) -> Any:
    """Places a train state on the mesh (env batch split, everything else replicated)."""
    return jax.device_put(state, state_shardings(state, mesh, seeds))


def sharded_runner(trainer: Any, k: int, mesh: Mesh, state_like: Any, seeds: int = 1):
    """Like `Trainer.runner`, jitted with explicit shardings over ``mesh``.

    Args:
      trainer: a `symmrl.ppo.train.Trainer`.
      k: updates per call.
      mesh: from `make_mesh`.
      state_like: a train state (or its `jax.eval_shape`) giving the pytree structure.
      seeds: independent seeds (vmapped).

    Returns:
      A jitted ``state -> (state, metrics)`` that donates its input.
    """
    check_divisible(trainer.cfg.num_envs, mesh)
    fn = lambda s: trainer.run_updates(s, k=k)
    if seeds > 1:
        fn = jax.vmap(fn)
    shardings = state_shardings(state_like, mesh, seeds)
    replicated = NamedSharding(mesh, PartitionSpec())
    return jax.jit(fn, in_shardings=(shardings,), out_shardings=(shardings, replicated),
                   donate_argnums=0)


def sharded_loop(trainer: Any, k_max: int, mesh: Mesh, state_like: Any, seeds: int = 1):
    """Like `sharded_runner`, but the number of updates is an argument: a jitted
    ``(state, n) -> (state, metrics)`` of ``n <= k_max`` updates
    (`Trainer.run_updates_upto`), one compiled program for every ``n``. Metrics are
    ``[k_max]`` (``[S, k_max]`` with seeds); rows from ``n`` on are NaN. Donates the state.
    """
    check_divisible(trainer.cfg.num_envs, mesh)
    fn = lambda s, n: trainer.run_updates_upto(s, n, k_max)
    if seeds > 1:
        fn = jax.vmap(fn, in_axes=(0, None))
    shardings = state_shardings(state_like, mesh, seeds)
    replicated = NamedSharding(mesh, PartitionSpec())
    return jax.jit(fn, in_shardings=(shardings, replicated),
                   out_shardings=(shardings, replicated), donate_argnums=0)
