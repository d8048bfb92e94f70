"""The env contract: a pure, unbatched `Env` and the `State` record it passes around.

`reset(key) -> State` and `step(state, action) -> State` are pure functions of their
inputs, so they can be jitted and vmapped. Batching, time limits, auto-reset, domain
randomization and observation history are thin wrappers (`symmrl.envs.wrappers`).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import Any

import jax
from flax import struct

from symmrl.symmetry import MDPSymmetry, ObsSpec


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
        Those named ``end/<name>`` (`symmrl.metrics.EPISODE_END`) describe how an
        episode ended: PPO logs their mean over the episodes that ended in the rollout,
        at the step they ended, as ``episode/<name>`` (e.g. which cause terminated it).
    """

    data: Any
    obs: jax.Array
    critic_obs: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    info: dict[str, Any] = struct.field(default_factory=dict)
    metrics: dict[str, Any] = struct.field(default_factory=dict)


def with_params(model: Any, params: Mapping[str, Any]) -> Any:
    """Returns ``model`` (e.g. an ``mjx.Model``) with some fields replaced.

    Args:
      model: a pytree dataclass with ``tree_replace`` or ``replace``.
      params: field name (dotted paths allowed, e.g. ``"opt.timestep"``) → full new value,
        e.g. ``{"geom_friction": model.geom_friction.at[0, 0].set(mu)}``. Under ``vmap``
        over ``params`` only these fields become batched.
    """
    if hasattr(model, "tree_replace"):
        return model.tree_replace(dict(params))
    return model.replace(**params)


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

    @property
    def action_limit(self) -> float | None:
        """The env clips every action entry to ``[-action_limit, action_limit]``; None: it
        does not clip (adapters report a bounded or an unbounded action space from this)."""
        return None

    @abc.abstractmethod
    def reset(self, key: jax.Array) -> State: ...

    @abc.abstractmethod
    def step(self, state: State, action: jax.Array) -> State: ...

    def mirror_state(self, state: State) -> State:
        """The mirror image of a whole state (obs of it is ρ(obs)). Optional."""
        raise NotImplementedError(f"{type(self).__name__} does not implement mirror_state")

    # ------------------------------------------------------------------ optional parts
    # Wrappers read these; the defaults make a plain env work unchanged.

    @property
    def obs_spec(self) -> ObsSpec | None:
        """Layout of one actor frame (``obs``), as named terms; None if undeclared.

        Needed by `ObsHistory`, which stacks frames and derives the wrapped symmetry.
        """
        return None

    @property
    def critic_extras_spec(self) -> ObsSpec | None:
        """Layout of the privileged extras: ``critic_obs = concat(obs, extras)``.

        None if undeclared. An empty extras part is ``ObsSpec(())``.
        """
        return None

    @property
    def history_length(self) -> int:
        """Frames the vector env stacks into ``obs`` (1: no history wrapper)."""
        return 1

    #: ``info`` entries that survive auto-reset (see `carry_over`): per-env domain-
    #: randomization parameters drawn once at creation ("dr") and replicated shared
    #: state such as curricula ("shared"). Override to change; missing keys are skipped.
    persistent_info: tuple[str, ...] = ("dr", "shared")

    def carry_over(self, old: State, new: State) -> State:
        """Copies what must persist from a finished episode's state into its reset state.

        Called unbatched by the auto-reset wrapper for every env every step (the result is
        selected with ``where`` only where the episode ended), so keep it cheap and pure.
        The default copies ``info[k]`` for ``k in persistent_info``; override for more.
        """
        keep = {k: old.info[k] for k in self.persistent_info if k in old.info}
        if not keep:
            return new
        return new.replace(info={**new.info, **keep})

    def update_shared(self, state: State) -> State:
        """Hook on the *batched* state (leaves ``[B, ...]``), called after each vector step.

        Tasks with global curricula update the replicated entries (conventionally
        ``info["shared"]``) from batch means here, keeping every leaf ``[B, ...]`` (see
        `symmrl.envs.wrappers.replicated_mean`). The default does nothing.
        """
        return state
