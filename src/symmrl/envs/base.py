"""The env contract: a pure, unbatched `Env` and the `State` record it passes around.

`reset(key) -> State` and `step(state, action) -> State` are pure functions of their
inputs, so they can be jitted and vmapped. Batching, time limits, auto-reset, domain
randomization and observation history are thin wrappers (`symmrl.envs.wrappers`).
"""

from __future__ import annotations

import abc
from typing import Any

import jax
from flax import struct

from symmrl.symmetry import MDPSymmetry


@struct.dataclass
class State:
    """Long-lived env state. Leaves are unbatched here; wrappers add a leading ``[B]``.

    Attributes:
      data: physics state (an ``mjx.Data``) or any pytree for pure-JAX envs.
      obs: ``[obs_size]`` actor observation (history frames included).
      critic_obs: ``[critic_obs_size]`` critic observation (actor obs + privileged extras).
      reward: ``[]`` reward of the last transition.
      terminated: ``[]`` float 1.0 where the MDP ended (fall, forbidden contact, NaN).
      truncated: ``[]`` float 1.0 where the episode was cut by the time limit only.
      info: task state carried between steps (commands, clocks, action history, keys).
      metrics: ``[]``-shaped scalars logged each step (every reward term, counters).
    """

    data: Any
    obs: jax.Array
    critic_obs: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    info: dict[str, Any] = struct.field(default_factory=dict)
    metrics: dict[str, Any] = struct.field(default_factory=dict)


class Env(abc.ABC):
    """A pure, unbatched environment with a declared mirror symmetry."""

    @property
    @abc.abstractmethod
    def obs_size(self) -> int: ...

    @property
    @abc.abstractmethod
    def critic_obs_size(self) -> int: ...

    @property
    @abc.abstractmethod
    def action_size(self) -> int: ...

    @property
    @abc.abstractmethod
    def symmetry(self) -> MDPSymmetry:
        """Representations of the actor obs, critic obs and action."""

    @property
    def episode_length(self) -> int:
        """Steps after which an episode is truncated."""
        return 1000

    @abc.abstractmethod
    def reset(self, key: jax.Array) -> State: ...

    @abc.abstractmethod
    def step(self, state: State, action: jax.Array) -> State: ...

    def mirror_state(self, state: State) -> State:
        """The mirror image of a whole state (obs of it is ρ(obs)). Optional."""
        raise NotImplementedError(f"{type(self).__name__} does not implement mirror_state")
