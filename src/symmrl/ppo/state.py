"""The train state: one plain pytree holding everything a run needs to continue exactly.

Parameters, optimiser state, the two symmetric observation normalisers, the batched env
state (every leaf ``[num_envs, ...]``), the PRNG key and counters. With ``--seeds S``
every leaf gains a leading ``[S]`` axis (``vmap`` over seeds). Being a plain pytree with
a leading env axis on per-env leaves, it can later be sharded over devices with a
``NamedSharding`` on that axis without changing the update.
"""

from __future__ import annotations

from typing import Any

import jax
from flax import struct

from symmrl.normalize import RunningStats


@struct.dataclass
class TrainState:
    """Everything that changes during training.

    Attributes:
      params: ``{"actor": ..., "critic": ...}`` network variables.
      opt_state: optax state of gradient clipping + Adam.
      obs_stats: running statistics of actor observations (symmetric under the obs rep).
      critic_stats: running statistics of critic observations (symmetric).
      env_state: the batched env `State` (leaves ``[num_envs, ...]``).
      key: ``[2]`` uint32 PRNG key the next update splits.
      learning_rate: ``[]`` current Adam step size (changes only when adaptive).
      update: ``[]`` int32, updates done so far.
    """

    params: Any
    opt_state: Any
    obs_stats: RunningStats
    critic_stats: RunningStats
    env_state: Any
    key: jax.Array
    learning_rate: jax.Array
    update: jax.Array
