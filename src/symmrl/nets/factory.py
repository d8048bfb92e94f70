"""The actor-critic factory: networks as values, so PPO never knows which variant it trains.

``make_actor_critic(kind, symmetry, ...)`` returns an `ActorCritic` holding two flax
modules and the three functions PPO calls (`init`, `actor_apply`, `critic_apply`).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Sequence
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from symmrl.nets.equivariant import (
    EquivariantMLP,
    InvariantMLP,
    equivariant_counts,
    export_dense,
)
from symmrl.nets.mlp import MLP, check_init
from symmrl.nets.policy import EquivariantPolicy, MLPPolicy, std_param_name
from symmrl.symmetry import MDPSymmetry

__all__ = ["KINDS", "ActorCritic", "count_params", "make_actor_critic", "param_counts"]

KINDS = ("equivariant", "mlp")


@dataclasses.dataclass(frozen=True, eq=False)
class ActorCritic:
    """A policy and a value network, as modules plus pure apply functions.

    Attributes:
      kind: ``"mlp"`` or ``"equivariant"``.
      actor: ``obs [..., O] -> (mean [..., A], log_std [A])``.
      critic: ``critic_obs [..., C] -> value`` (``[..., 1]`` for "mlp", ``[...]`` else).
      symmetry: the env's `MDPSymmetry` (sizes; reps for "equivariant").
      actor_hidden, critic_hidden, activation, init_std, std_param, weight_init,
        actor_out_scale, adaptation_hidden: as given to the factory.
    """

    kind: str
    actor: nn.Module
    critic: nn.Module
    symmetry: MDPSymmetry
    actor_hidden: tuple[int, ...]
    critic_hidden: tuple[int, ...]
    activation: str | Callable
    init_std: float
    std_param: str = "log"
    weight_init: str = "lecun"
    actor_out_scale: float = 1.0
    adaptation_hidden: tuple[int, ...] = ()

    @property
    def obs_size(self) -> int:
        return self.symmetry.obs.size

    @property
    def critic_obs_size(self) -> int:
        return self.symmetry.critic_obs.size

    @property
    def action_size(self) -> int:
        return self.symmetry.action.size

    def init(self, key: jax.Array) -> dict[str, Any]:
        """Returns ``{"actor": variables, "critic": variables}``."""
        ka, kc = jax.random.split(key)
        return {
            "actor": self.actor.init(ka, jnp.zeros((1, self.obs_size), jnp.float32)),
            "critic": self.critic.init(kc, jnp.zeros((1, self.critic_obs_size), jnp.float32)),
        }

    def actor_apply(self, params: Any, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``obs [..., O] -> (mean [..., A], log_std [A])``."""
        return self.actor.apply(params, obs)

    def critic_apply(self, params: Any, critic_obs: jax.Array) -> jax.Array:
        """``critic_obs [..., C] -> value [...]``."""
        v = self.critic.apply(params, critic_obs)
        return v[..., 0] if self.kind == "mlp" else v

    def export_dense(self, params: dict[str, Any]) -> tuple[ActorCritic, dict[str, Any]]:
        """Bakes equivariant weights into the "mlp" variant of the same widths.

        Returns:
          ``(dense_ac, dense_params)``: ``dense_ac`` is ``make_actor_critic("mlp", ...)``
          with the same arguments, and its apply functions on ``dense_params`` equal this
          net's on ``params`` (float rounding aside), at dense-MLP cost. For an "mlp"
          ActorCritic, returns ``(self, params)``.
        """
        dense_ac = make_actor_critic(
            "mlp", self.symmetry, self.actor_hidden, self.critic_hidden,
            self.activation, self.init_std, std_param=self.std_param, weight_init=self.weight_init,
            actor_out_scale=self.actor_out_scale, adaptation_hidden=self.adaptation_hidden,
        )
        if self.kind == "mlp":
            return self, params
        actor_params = params["actor"]["params"]
        _, mean_vars = export_dense(self.actor.mean_module(), {"params": actor_params["mean"]})
        orbit, _ = self.actor.action_orbits()
        tied, name = std_param_name(self.std_param, True), std_param_name(self.std_param, False)
        std = jnp.asarray(np.asarray(actor_params[tied])[orbit])
        _, critic_vars = export_dense(self.critic, params["critic"])
        actor_vars = {"params": {"mean": mean_vars["params"], name: std}}
        if self.adaptation_hidden:
            _, adapt_vars = export_dense(self.actor.adaptation_module(),
                                         {"params": actor_params["adaptation"]})
            actor_vars["params"]["adaptation"] = adapt_vars["params"]
        return dense_ac, {"actor": actor_vars, "critic": critic_vars}


def make_actor_critic(
    kind: str,
    symmetry: MDPSymmetry,
    actor_hidden: Sequence[int],
    critic_hidden: Sequence[int],
    activation: str | Callable = "elu",
    init_std: float = 1.0,
    *,
    std_param: str = "log",
    weight_init: str = "lecun",
    actor_out_scale: float = 1.0,
    adaptation_hidden: Sequence[int] = (),
) -> ActorCritic:
    """Builds the actor-critic of one kind for an env's symmetry.

    Args:
      kind: ``"mlp"`` (dense nets, free log-std) or ``"equivariant"`` (EquivariantPolicy on
        ``symmetry.obs → symmetry.action`` with orbit-tied log-std, InvariantMLP critic on
        ``symmetry.critic_obs``; hidden widths must be multiples of |G|).
      symmetry: the env's `MDPSymmetry`.
      actor_hidden, critic_hidden: hidden widths, e.g. ``(512, 256, 128)``.
      activation: a pointwise activation name (see `symmrl.nets.ACTIVATIONS`) or callable.
      init_std: the initial action std.
      std_param: ``"log"`` (the parameter is log σ) or ``"raw"`` (σ itself, clamped at
        1e-3, as rsl_rl); see `symmrl.nets.policy.STD_PARAMS`.
      weight_init: ``"lecun"`` or ``"torch"`` (PyTorch's ``nn.Linear`` default, as the
        reference), for every layer of both nets; see `symmrl.nets.INITS`.
      actor_out_scale: multiplies the initial kernel of the actor's mean output layer
        (e.g. 0.01: near-zero initial means).
      adaptation_hidden: hidden widths of an adaptation module, an MLP of the actor's
        observation whose output (``symmetry.adaptation``, the representation the task
        declares) the actor's mean network reads along with the observation; trained end
        to end. Equivariant for ``"equivariant"``. Empty: none.

    Raises:
      ValueError: for an unknown ``kind``, ``std_param`` or ``weight_init``, (equivariant) a
        width not a multiple of |G|, or an adaptation module for a task that declares no
        ``symmetry.adaptation``.
    """
    actor_hidden, critic_hidden = tuple(actor_hidden), tuple(critic_hidden)
    adaptation_hidden = tuple(adaptation_hidden)
    std_param_name(std_param, False)  # fail now on a bad name
    check_init(weight_init)
    if adaptation_hidden and symmetry.adaptation is None:
        raise ValueError("adaptation_hidden is set, but the task declares no adaptation "
                         "output (MDPSymmetry.adaptation); leave adaptation_hidden empty")
    if kind == "mlp":
        latent = symmetry.adaptation.size if adaptation_hidden else 0
        actor = MLPPolicy(actor_hidden, symmetry.action.size, activation, init_std, std_param,
                          weight_init, actor_out_scale, adaptation_hidden, latent)
        critic = MLP(critic_hidden, 1, activation, weight_init)
    elif kind == "equivariant":
        actor = EquivariantPolicy(
            symmetry.obs, symmetry.action, actor_hidden, activation, init_std, std_param,
            weight_init, actor_out_scale, adaptation_hidden,
            symmetry.adaptation if adaptation_hidden else None,
        )
        critic = InvariantMLP(symmetry.critic_obs, critic_hidden, activation, weight_init)
        actor.mean_module().reps()  # fail now, not at init, on a bad width
        if adaptation_hidden:
            actor.adaptation_module().reps()
        critic.reps()
    else:
        raise ValueError(f"unknown network kind {kind!r}; choose one of: {', '.join(KINDS)}")
    return ActorCritic(
        kind, actor, critic, symmetry, actor_hidden, critic_hidden, activation, init_std,
        std_param, weight_init, actor_out_scale, adaptation_hidden,
    )


def count_params(tree: Any) -> int:
    """The number of scalars in a pytree of arrays."""
    return int(sum(np.size(x) for x in jax.tree_util.tree_leaves(tree)))


def param_counts(net: Any, in_size: int | None = None) -> tuple[int, int]:
    """``(free, dense)`` parameter counts: trained scalars vs those of the dense equivalent.

    Args:
      net: an `EquivariantMLP`, `InvariantMLP`, `EquivariantPolicy`, `MLP`, `MLPPolicy`
        or `ActorCritic` (policies include their log-std: per orbit vs per action).
      in_size: the input width, needed only for a bare `MLP` / `MLPPolicy`.

    Raises:
      TypeError: for another object; ValueError: if ``in_size`` is needed and missing.
    """
    if isinstance(net, ActorCritic):
        a = param_counts(net.actor, net.obs_size)
        c = param_counts(net.critic, net.critic_obs_size)
        return a[0] + c[0], a[1] + c[1]
    if isinstance(net, (EquivariantMLP, InvariantMLP)):
        return equivariant_counts(net)
    if isinstance(net, EquivariantPolicy):
        free, dense = equivariant_counts(net.mean_module())
        adapt = net.adaptation_module()
        if adapt is not None:
            free, dense = (a + b for a, b in zip((free, dense), equivariant_counts(adapt),
                                                 strict=True))
        _, n_orbits = net.action_orbits()
        return free + n_orbits, dense + len(net.action_orbits()[0])
    if isinstance(net, (MLP, MLPPolicy)):
        if in_size is None:
            raise ValueError(f"param_counts of a {type(net).__name__} needs in_size")
        dense = lambda widths: sum(a * b + b for a, b in itertools.pairwise(widths))
        if isinstance(net, MLP):
            n = dense((in_size, *tuple(net.hidden), net.out_size))
            return n, n
        n = net.action_size  # the log-std
        if net.adaptation_hidden:
            n += dense((in_size, *tuple(net.adaptation_hidden), net.latent_size))
            in_size += net.latent_size
        n += dense((in_size, *tuple(net.hidden), net.action_size))
        return n, n
    raise TypeError(f"param_counts does not know {type(net).__name__}")
